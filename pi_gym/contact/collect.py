"""Collect rollout datasets: reference gaits on the locomotion environments, written as HDF5 shards.

The collection is a deterministic list of shards: shard ``k`` holds episodes ``k * E .. (k + 1) * E - 1``, and
episode ``i`` walks configuration ``i mod n`` of the (terrain, gait, friction) grid with seed ``seed + i``.
Shards are written atomically, so a killed collection leaves every finished shard readable, and rerunning the
same command skips them and resumes.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import multiprocessing
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..encoding import ENCODING_VERSION
from ..envs import LocomotionEnv
from ..envs.gaits import GaitController, get_gait
from ..envs.robots import get_robot
from ..envs.terrain import check_terrain
from .data import check_shard, write_shard

DEFAULT_NOISE = {
    "joint_pos": 0.01,
    "joint_vel": 0.2,
    "foot_pos": 0.005,
    "foot_vel": 0.05,
    "joint_torque": 0.5,
    "foot_force": 2.0,
    "base_ang_vel": 0.05,
    "base_lin_acc": 0.2,
}
"""Default Gaussian sensor noise (standard deviation, in each signal's unit)."""


@dataclass(frozen=True)
class CollectConfig:
    """What to collect.

    Args:
        robot: Robot name.
        terrains: Terrain names.
        gaits: Gait names.
        frictions: Ground friction coefficients (> 0).
        samples: Steps to collect at least (episodes end early on a fall).
        out: Output directory.
        episodes_per_shard: Episodes in one shard file.
        seconds: Length of an episode, seconds.
        control_dt: Seconds per step.
        noise: Sensor noise per signal (see :data:`DEFAULT_NOISE`); an empty mapping for none.
        seed: Seed of episode 0.
    """

    robot: str
    terrains: tuple[str, ...] = ("flat",)
    gaits: tuple[str, ...] = ("trot",)
    frictions: tuple[float, ...] = (1.0,)
    samples: int = 10_000
    out: str = "data"
    episodes_per_shard: int = 10
    seconds: float = 20.0
    control_dt: float = 0.02
    noise: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_NOISE))
    seed: int = 0

    def __post_init__(self) -> None:
        get_robot(self.robot)
        for t in self.terrains:
            check_terrain(t)
        for g in self.gaits:
            get_gait(g)
        if not self.terrains or not self.gaits or not self.frictions:
            raise ValueError("give at least one terrain, gait and friction")
        bad = [f for f in self.frictions if not f > 0]
        if bad:
            raise ValueError(f"frictions must be > 0, got {bad}")
        if self.samples < 1 or self.episodes_per_shard < 1 or self.seconds <= 0:
            raise ValueError(f"samples, episodes_per_shard and seconds must be positive, got {self}")

    @property
    def grid(self) -> list[tuple[str, str, float]]:
        """The (terrain, gait, friction) configurations, in episode order."""
        return list(itertools.product(self.terrains, self.gaits, self.frictions))

    def shard_path(self, index: int) -> Path:
        """File of shard ``index``."""
        return Path(self.out) / f"shard-{index:05d}.h5"


_ENVS: dict[tuple, LocomotionEnv] = {}  # one env per (config, terrain, friction) in each worker process


def _env(config: CollectConfig, terrain: str, friction: float) -> LocomotionEnv:
    key = (config.robot, terrain, friction, config.control_dt, json.dumps(config.noise, sort_keys=True))
    if key not in _ENVS:
        _ENVS[key] = LocomotionEnv(
            config.robot,
            terrain=terrain,
            friction=friction,
            noise=config.noise,
            action_scale=1.0,
            control_dt=config.control_dt,
        )
    return _ENVS[key]


def rollout(config: CollectConfig, episode: int) -> dict[str, Any]:
    """Walk one episode with the reference gait of its configuration; return its arrays and attributes."""
    terrain, gait, friction = config.grid[episode % len(config.grid)]
    env = _env(config, terrain, friction)
    seed = config.seed + episode
    obs, info = env.reset(seed=seed)
    controller = GaitController(env, gait)
    steps = round(config.seconds / env.dt)
    record: dict[str, list] = {
        k: [] for k in ("signals", "clean_signals", "contact", "contact_force", "foot_speed", "command")
    }
    fell = False
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(controller.action())
        record["signals"].append(obs["proprio"])
        record["clean_signals"].append(info["clean_proprio"])
        record["contact"].append(info["contact"])
        record["contact_force"].append(info["contact_force"])
        record["foot_speed"].append(info["foot_speed"])
        record["command"].append(obs["command"])
        if terminated:
            fell = True
            break
    arrays = {k: np.asarray(v, dtype=bool if k == "contact" else np.float32) for k, v in record.items()}
    arrays["attrs"] = {
        "robot": config.robot,
        "terrain": terrain,
        "gait": gait,
        "friction": friction,
        "seed": seed,
        "dt": env.dt,
        "encoding_version": ENCODING_VERSION,
        "fell": fell,
        "steps": len(arrays["signals"]),
        "command": env.command,
    }
    return arrays


def collect_shard(config: CollectConfig, index: int) -> tuple[int, int]:
    """Collect and write shard ``index``; return ``(index, steps)``."""
    first = index * config.episodes_per_shard
    episodes = [rollout(config, e) for e in range(first, first + config.episodes_per_shard)]
    env = next(iter(_ENVS.values()))
    meta = {
        "robot": config.robot,
        "signals": list(env.layout.signals),
        "feature_names": list(env.layout.feature_names),
        "legs": [[leg.name, list(leg.cell)] for leg in env.layout.morphology.legs],
        "grid": list(env.layout.morphology.grid),
        "dt": env.dt,
        "config": json.dumps(asdict(config)),
    }
    write_shard(config.shard_path(index), episodes, meta)
    return index, sum(len(e["signals"]) for e in episodes)


def _shard_job(args: tuple[CollectConfig, int]) -> tuple[int, int]:
    return collect_shard(*args)


def collect(
    config: CollectConfig,
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Collect shards until at least ``config.samples`` steps exist in ``config.out``; resume what exists.

    Args:
        config: What to collect.
        workers: Worker processes (on this machine).
        ray_address: Address of a Ray cluster to run the shards on instead (``pip install 'pi-gym[ray]'``;
            workers must see ``config.out``).
        progress: Show a progress bar.
        log: Where messages go.

    Returns:
        ``{"shards": n, "samples": steps, "resumed": shards found finished}``.
    """
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    for partial in out.glob("shard-*.h5.partial"):
        partial.unlink()  # a shard interrupted while being written: collected again below
    done: dict[int, int] = {}
    for path in sorted(out.glob("shard-*.h5")):
        index = int(path.stem.split("-")[1])
        try:
            done[index] = check_shard(path)
        except ValueError as err:
            log(f"re-collecting {path.name}: {err}")
            path.unlink()
    resumed = len(done)
    total = sum(done.values())
    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(_progress(config.samples, total)) if progress else None
        if ray_address:
            run = _ray_runner(ray_address)
        elif workers > 1:
            pool = stack.enter_context(multiprocessing.get_context("spawn").Pool(workers))
            run = lambda jobs: list(pool.imap_unordered(_shard_job, jobs))  # noqa: E731
        else:
            run = lambda jobs: [_shard_job(job) for job in jobs]  # noqa: E731
        index = 0
        while total < config.samples:
            wave = []
            while len(wave) < max(workers, 1) * 2:
                if index not in done:
                    wave.append(index)
                index += 1
            for shard, steps in run([(config, i) for i in wave]):
                done[shard] = steps
                total += steps
                if bar is not None:
                    bar.update(steps)
    return {"shards": len(done), "samples": total, "resumed": resumed}


def _progress(total: int, initial: int):
    from tqdm import tqdm

    return tqdm(total=total, initial=min(initial, total), unit="step", desc="collect")


def _ray_runner(address: str) -> Callable[[Sequence[tuple]], list[tuple[int, int]]]:
    try:
        import ray
    except ImportError as err:
        raise ImportError("the Ray backend needs Ray: pip install 'pi-gym[ray]'") from err
    ray.init(address=address, ignore_reinit_error=True)
    remote = ray.remote(_shard_job)
    return lambda jobs: ray.get([remote.remote(job) for job in jobs])
