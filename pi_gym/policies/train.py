"""Train and evaluate SB3 agents on raw, stacked or PI observations (``pi-gym train`` and ``evaluate``).

A run directory holds ``run.json`` (what was trained, how long it took), ``model.zip`` (the final agent),
``best_model.zip`` and ``evaluations.npz`` (SB3's ``EvalCallback``), ``checkpoints/`` and ``tensorboard/``.
Loading a run never unpickles: every pickled entry of SB3's archive is replaced by a value rebuilt from
``run.json`` (see :func:`load_agent`).
"""

from __future__ import annotations

import json
import time
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack

from ..sb3 import make_sb3_vec_env
from . import PIPolicy, PISACPolicy

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
OBS_MODES = ("raw", "stack", "pi", "pi+contact")
"""Observations: the env's own (``raw``), the env's own stacked over the PI window (``stack``), PIs (``pi``),
PIs and the pretrained head's contact probabilities (``pi+contact``)."""


@dataclass(frozen=True)
class RunConfig:
    """One training run.

    Args:
        env_id: A Gymnasium id (e.g. ``Ant-v5``, ``pi_gym/B2-v0``).
        algo: ``ppo`` or ``sac``.
        obs: One of :data:`OBS_MODES`.
        timesteps: Environment steps.
        seed: Seed of the agent and the environments.
        n_envs: Parallel environments.
        window: PI window, and the number of stacked frames for ``stack``.
        env_kwargs: Keyword arguments of ``gym.make``.
        contact_head: The bundled head (or saved model directory) for ``pi+contact``.
        eval_freq: Environment steps between evaluations.
        eval_episodes: Episodes per evaluation.
        checkpoint_freq: Environment steps between checkpoints.
        algo_kwargs: Keyword arguments of the SB3 algorithm (JSON values: learning rate, n_steps, ...).
    """

    env_id: str
    algo: str = "ppo"
    obs: str = "pi"
    timesteps: int = 1_000_000
    seed: int = 0
    n_envs: int = 4
    window: int = 10
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    contact_head: str = "b2"
    eval_freq: int = 20_000
    eval_episodes: int = 5
    checkpoint_freq: int = 100_000
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {list(ALGOS)}, got {self.algo!r}")
        if self.obs not in OBS_MODES:
            raise ValueError(f"obs must be one of {list(OBS_MODES)}, got {self.obs!r}")
        if self.timesteps < 1 or self.n_envs < 1:
            raise ValueError(f"timesteps and n_envs must be >= 1, got {self.timesteps} and {self.n_envs}")


class _TimedEval(EvalCallback):
    """SB3's ``EvalCallback``, also counting the seconds spent evaluating (left out of the training rate)."""

    seconds = 0.0

    def _on_step(self) -> bool:
        start = time.perf_counter()
        result = super()._on_step()
        self.seconds += time.perf_counter() - start
        return result


def make_env(config: RunConfig, n_envs: int, seed: int) -> VecEnv:
    """The vector env of a run: its observations as ``config.obs`` says, every sub-env in a ``Monitor``."""
    if config.obs in ("raw", "stack"):
        venv = make_vec_env(config.env_id, n_envs, seed=seed, env_kwargs=config.env_kwargs)
        return VecFrameStack(venv, config.window) if config.obs == "stack" else venv
    venv = make_sb3_vec_env(
        config.env_id, n_envs, env_kwargs=config.env_kwargs, window=config.window,
        contact_head=config.contact_head if config.obs == "pi+contact" else None,
    )  # fmt: skip
    venv.seed(seed)
    return venv


def policy_for(config: RunConfig, env: VecEnv) -> Any:
    """The policy of a run: :class:`PIPolicy` on PIs, SB3's MLP (multi-input for a ``Dict``) otherwise."""
    if config.obs.startswith("pi"):
        return PIPolicy if config.algo == "ppo" else PISACPolicy
    return "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"


def train(config: RunConfig, out: str | Path, progress: bool = True) -> dict[str, Any]:
    """Train one agent with evaluation and checkpoint callbacks; save it and ``run.json`` in ``out``.

    Returns the run record: the config, wall time (and how much of it went to evaluations), training steps
    per second (evaluation time left out) and the final evaluation.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env, eval_env = make_env(config, config.n_envs, config.seed), make_env(config, 1, config.seed + 10_000)
    agent = ALGOS[config.algo](
        policy_for(config, env), env, seed=config.seed, tensorboard_log=str(out / "tensorboard"),
        **config.algo_kwargs,
    )  # fmt: skip
    evaluation = _TimedEval(
        eval_env, n_eval_episodes=config.eval_episodes, log_path=str(out), best_model_save_path=str(out),
        eval_freq=max(config.eval_freq // config.n_envs, 1), verbose=0,
    )  # fmt: skip
    callbacks = [
        evaluation,
        CheckpointCallback(max(config.checkpoint_freq // config.n_envs, 1), str(out / "checkpoints")),
    ]
    start = time.perf_counter()
    agent.learn(config.timesteps, callback=callbacks, progress_bar=progress)
    seconds = time.perf_counter() - start
    agent.save(out / "model.zip")
    returns, lengths = evaluate_policy(
        agent, eval_env, n_eval_episodes=config.eval_episodes, return_episode_rewards=True
    )
    record = {
        "config": asdict(config),
        "seconds": seconds,
        "evaluation_seconds": evaluation.seconds,
        "steps_per_second": config.timesteps / (seconds - evaluation.seconds),
        "final": {"mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)),
                  "mean_length": float(np.mean(lengths)), "episodes": len(returns)},
    }  # fmt: skip
    (out / "run.json").write_text(json.dumps(record, indent=1))
    env.close()
    eval_env.close()
    return record


def load_agent(run: str | Path, env: VecEnv | None = None) -> tuple[BaseAlgorithm, RunConfig, VecEnv]:
    """The final agent of a run directory, and its config and (evaluation) env.

    SB3 archives store some entries (spaces, schedules, policy keyword arguments, the last observation) with
    cloudpickle; every such entry is replaced by a value rebuilt from ``run.json`` or by ``None``, so loading
    executes no pickled code. The weights are read by ``torch.load(weights_only=True)``.

    Raises:
        ValueError: If ``run`` has no ``run.json`` or ``model.zip``.
    """
    run = Path(run)
    try:
        record = json.loads((run / "run.json").read_text())
        with zipfile.ZipFile(run / "model.zip") as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, json.JSONDecodeError, zipfile.BadZipFile) as err:
        raise ValueError(f"{run} is not a pi-gym training run (run.json and model.zip): {err}") from None
    config = RunConfig(**record["config"])
    env = env if env is not None else make_env(config, 1, config.seed + 20_000)
    custom: dict[str, Any] = {k: None for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}
    custom.update(
        observation_space=env.observation_space, action_space=env.action_space,
        policy_class=policy_for(config, env), policy_kwargs={}, lr_schedule=_constant, learning_rate=0.0,
        clip_range=_constant, clip_range_vf=None,
    )  # fmt: skip
    if isinstance(custom["policy_class"], str):
        custom["policy_class"] = ALGOS[config.algo].policy_aliases[custom["policy_class"]]
    agent = ALGOS[config.algo].load(run / "model.zip", env=env, custom_objects=custom)
    return agent, config, env


def _constant(_: float) -> float:
    return 0.0


def evaluate(run: str | Path, episodes: int = 10, deterministic: bool = True) -> dict[str, float]:
    """Mean and std of the returns of a run's final agent over ``episodes`` fresh episodes."""
    agent, _, env = load_agent(run)
    returns, lengths = evaluate_policy(
        agent, env, n_eval_episodes=episodes, deterministic=deterministic, return_episode_rewards=True
    )
    env.close()
    return {"mean_return": float(np.mean(returns)), "std_return": float(np.std(returns)),
            "mean_length": float(np.mean(lengths)), "episodes": episodes}  # fmt: skip
