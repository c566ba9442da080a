"""The RL benchmark's harness: sets of runs, baselines on the same episodes, records, statistics and curves.

A :class:`BenchmarkSet` fixes an env, the observation modes it compares, the seeds, one PPO configuration
for every mode, each mode's policy widths (``b2-history``'s capacity matched; the table prints the counts) and
the baselines that give its numbers meaning. :func:`run_set` trains the runs that have no record yet, each
with :func:`~pi_gym.policies.train.train` in a scratch folder (resumed where a run was stopped), and copies
each finished run's small results — ``run.json`` (config, code commit, package versions, final
evaluation) and ``evaluations.json`` (every evaluated episode) — to the results folder; checkpoints stay in
the scratch folder. Every run of a set, and every baseline, is evaluated on the same fixed episodes
(:mod:`pi_gym.policies.evaluation`). :func:`table` gives each mode's mean and 95 % bootstrap interval over
seeds, and the paired differences per seed against the set's reference mode; :func:`plot_curves` draws the
learning curves with the baselines on the same axes; :func:`throughput` times one configuration's training.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.env_util import make_vec_env

from ..extras import require
from ..provenance import provenance
from ..records import claimed, mean_ci, paired, write_atomically
from .evaluation import EVAL_SEED, run_episodes, summary
from .train import OBS_MODES, RunConfig, config_difference, same_config, train


@dataclass(frozen=True)
class BenchmarkSet:
    """One comparison: an env, the modes compared on it, their seeds, and one training configuration.

    Args:
        name: The set's name (its folder in the results).
        env_id: A Gymnasium id.
        env_kwargs: Keyword arguments of ``gym.make`` (JSON values).
        modes: Observation modes (:data:`~pi_gym.policies.train.OBS_MODES`), in the table's order.
        seeds: Training seeds.
        timesteps: Environment steps of every run.
        n_envs: Parallel environments of every run.
        algo_kwargs: PPO's keyword arguments, the same for every mode.
        policy_kwargs: Per mode, SB3's ``policy_kwargs`` (the widths that match the modes' capacities).
        baselines: Policies without learning, each ``{"env_kwargs": ..., "what": ...}``: the env made with
            these keyword arguments over ``env_kwargs``, driven by zero actions, on the same episodes.
        reference: The mode that paired differences are taken against.
        metrics: The table's metrics (:data:`~pi_gym.policies.evaluation.METRICS`), the primary first.
        eval_freq: Steps between the learning curve's evaluations.
        eval_episodes: Episodes of each point of the learning curve (the first of the fixed set).
        final_episodes: Episodes of the final evaluation.
        contact_head: The contact head of ``pi+contact``.
        window: History window of the stacked and PI modes.
        anchor: A published result the reference mode should reproduce, ``(what, mean, spread)`` of its
            first metric (drawn on the curves, checked by the report).
    """

    name: str
    env_id: str
    env_kwargs: dict[str, Any]
    modes: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: int
    n_envs: int
    algo_kwargs: dict[str, Any]
    policy_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    baselines: dict[str, dict[str, Any]] = field(default_factory=dict)
    reference: str = "proprio"
    metrics: tuple[str, ...] = ("return",)
    eval_freq: int = 100_000
    eval_episodes: int = 10
    final_episodes: int = 50
    contact_head: str = "b2"
    window: int = 10
    anchor: tuple[str, float, float] | None = None

    def __post_init__(self) -> None:
        unknown = [m for m in self.modes if m not in OBS_MODES]
        if unknown:
            raise ValueError(f"set {self.name!r}: unknown modes {unknown}; modes are {list(OBS_MODES)}")
        if self.reference not in self.modes:
            raise ValueError(
                f"set {self.name!r}: the reference {self.reference!r} is not one of {self.modes}"
            )

    def check_modes(self, modes: Sequence[str]) -> list[str]:
        """``modes`` if every one belongs to the set; else a one-line error naming the set's modes."""
        unknown = [m for m in modes if m not in self.modes]
        if unknown:
            raise ValueError(
                f"set {self.name!r} has no mode {', '.join(unknown)}; its modes are {list(self.modes)}"
            )
        return list(modes)

    def config(self, mode: str, seed: int) -> RunConfig:
        """The :class:`~pi_gym.policies.train.RunConfig` of one run of the set."""
        algo_kwargs = dict(self.algo_kwargs)
        if mode in self.policy_kwargs:
            algo_kwargs["policy_kwargs"] = self.policy_kwargs[mode]
        return RunConfig(
            self.env_id, obs=mode, timesteps=self.timesteps, seed=seed, n_envs=self.n_envs,
            window=self.window, env_kwargs=self.env_kwargs, contact_head=self.contact_head,
            eval_freq=self.eval_freq, eval_episodes=self.eval_episodes, checkpoint_freq=self.eval_freq,
            algo_kwargs=algo_kwargs, final_episodes=self.final_episodes, eval_seed=EVAL_SEED,
        )  # fmt: skip


def run_name(mode: str, seed: int) -> str:
    """The folder of one run in a set's results: ``<mode>-<seed>``."""
    return f"{mode}-{seed}"


def run_baselines(bset: BenchmarkSet, results: Path) -> dict[str, dict[str, Any]]:
    """Every baseline of the set on its final evaluation's episodes, computed once and kept in ``results``.

    Returns ``{name: record}``; a record holds the env arguments, the code's provenance, the episodes and
    their summary.
    """
    out = {}
    for name, spec in bset.baselines.items():
        path = results / bset.name / "baselines" / f"{name}.json"
        env_kwargs = {**bset.env_kwargs, **spec["env_kwargs"]}
        if path.is_file():
            record = json.loads(path.read_text())
            if (
                record["env_kwargs"] == json.loads(json.dumps(env_kwargs))
                and record["episodes_run"] == bset.final_episodes
            ):
                out[name] = record
                continue
        env = make_vec_env(bset.env_id, bset.final_episodes, env_kwargs=env_kwargs)
        episodes = run_episodes(env, None, EVAL_SEED)
        env.close()
        record = {
            "baseline": name, "what": spec["what"], "env_id": bset.env_id, "env_kwargs": env_kwargs,
            "episodes_run": bset.final_episodes, "provenance": provenance(), "final": summary(episodes),
            "episodes": episodes,
        }  # fmt: skip
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(record, indent=1))
        out[name] = record
    return out


def finished(bset: BenchmarkSet, mode: str, seed: int, results: Path) -> dict[str, Any] | None:
    """The record of a finished run in ``results``; ``None`` if there is none.

    Raises:
        ValueError: If the record there is of another config than the set's (one line naming the fields).
    """
    path = results / bset.name / run_name(mode, seed) / "run.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    config = bset.config(mode, seed)
    if not same_config(config, record["config"]):
        raise ValueError(
            f"{path} is a run of another config ({config_difference(config, record['config'])}); move it "
            "away to train this set's run"
        )
    return record


def run_set(
    bset: BenchmarkSet,
    results: Path,
    scratch: Path,
    modes: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
    allow_new_commit: bool = False,
    on_finished: Callable[[Path], Any] | None = None,
    log: Callable[[str], Any] = print,
) -> list[dict[str, Any]]:
    """Train the runs of ``bset`` (or of ``modes`` x ``seeds``) that have no record in ``results``.

    Runs are taken in order, seed-major (every mode's first seed, then every mode's second, ...), so a queue
    stopped half-way leaves comparable modes. Several processes can share a queue: each claims a run before
    it trains it and skips those that a live process holds. A stopped run resumes from its last resume
    point in ``scratch`` (refused if other code trained it, unless ``allow_new_commit``). Baselines are
    computed first. ``on_finished`` gets each finished run's results folder (e.g. to commit it).

    Returns the records of the runs trained by this call.
    """
    modes = bset.check_modes(modes or bset.modes)
    seeds = list(seeds or bset.seeds)
    run_baselines(bset, results)
    done = []
    for seed in seeds:
        for mode in modes:
            if finished(bset, mode, seed, results) is not None:
                continue
            work = scratch / bset.name / run_name(mode, seed)
            with claimed(work) as mine:
                if not mine or finished(bset, mode, seed, results) is not None:
                    log(f"{bset.name} {mode} seed {seed}: another process trains it, or trained it")
                    continue
                record = train(
                    bset.config(mode, seed), work, progress=False, log=log, resume=True,
                    allow_new_commit=allow_new_commit,
                )  # fmt: skip
                target = results / bset.name / run_name(mode, seed)
                target.mkdir(parents=True, exist_ok=True)
                shutil.copy(work / "evaluations.json", target / "evaluations.json")
                # last, whole: its presence marks the run done
                write_atomically(target / "run.json", (work / "run.json").read_text())
            final = record["final"]
            log(f"{bset.name} {mode} seed {seed}: " + ", ".join(f"{m} {final[m]}" for m in bset.metrics))
            done.append(record)
            if on_finished is not None:
                on_finished(target)
    return done


def load_runs(bset: BenchmarkSet, results: Path) -> dict[str, list[dict[str, Any]]]:
    """The finished runs of each mode, each a record with its ``evaluations`` (``evaluations.json``)."""
    runs: dict[str, list[dict[str, Any]]] = {}
    for mode in bset.modes:
        for seed in bset.seeds:
            record = finished(bset, mode, seed, results)
            if record is None:
                continue
            folder = results / bset.name / run_name(mode, seed)
            record["evaluations"] = json.loads((folder / "evaluations.json").read_text())
            runs.setdefault(mode, []).append(record)
    return runs


def table(bset: BenchmarkSet, results: Path) -> list[dict[str, Any]]:
    """One row per mode with finished runs, then one per baseline: the numbers of the set's table.

    A mode's row: ``mode``, ``seeds``, ``parameters``, ``steps_per_second``, and per metric ``{metric: (mean,
    low, high)}`` (the mean over seeds of each run's final evaluation, with its 95 % bootstrap interval) and
    ``{metric}_diff`` (the paired difference from the reference mode, seed by seed over the seeds both have:
    ``(mean, low, high, per_seed)``). A baseline's row: ``mode`` (its name), ``what`` and per metric the mean
    over its episodes with the bootstrap interval over episodes.
    """
    runs = load_runs(bset, results)
    reference = {r["config"]["seed"]: r["final"] for r in runs.get(bset.reference, [])}
    rows = []
    for mode, records in runs.items():
        row: dict[str, Any] = {
            "mode": mode, "seeds": len(records), "parameters": records[0]["parameters"],
            "steps_per_second": float(np.mean([r["steps_per_second"] for r in records])),
            "minutes": float(np.mean([r["seconds"] for r in records]) / 60),
        }  # fmt: skip
        for metric in bset.metrics:
            row[metric] = mean_ci([r["final"][metric] for r in records])
            if mode != bset.reference:
                values = {r["config"]["seed"]: r["final"][metric] for r in records}
                if diff := paired(values, {s: final[metric] for s, final in reference.items()}):
                    row[f"{metric}_diff"] = diff
        rows.append(row)
    for name, record in run_baselines_if_done(bset, results).items():
        row = {"mode": name, "what": record["what"], "seeds": 0}
        for metric in bset.metrics:
            values = [e[metric] for e in record["episodes"] if e[metric] is not None]
            row[metric] = mean_ci([float(v) for v in values])
        rows.append(row)
    return rows


def run_baselines_if_done(bset: BenchmarkSet, results: Path) -> dict[str, dict[str, Any]]:
    """The baselines' records already in ``results`` (none is computed)."""
    folder = results / bset.name / "baselines"
    return {
        name: json.loads((folder / f"{name}.json").read_text())
        for name in bset.baselines
        if (folder / f"{name}.json").is_file()
    }


def curve(record: dict[str, Any], metric: str) -> tuple[np.ndarray, np.ndarray]:
    """A run's learning curve of ``metric``: the evaluations' steps and their episodes' means."""
    points = record["evaluations"]["curve"]
    steps = np.array([p["timesteps"] for p in points])
    values = np.array([summary(p["episodes"])[metric] for p in points], dtype=float)
    return steps, values


def plot_curves(bset: BenchmarkSet, results: Path, path: Path) -> None:
    """Write the learning curves of every mode to a PNG at ``path``, one panel per metric.

    Each mode: the mean over seeds, a band from the lowest to the highest seed; each baseline: a level line
    on the same axes.
    """
    require("matplotlib", "viz", "drawing learning curves").use("Agg")
    plt = require("matplotlib.pyplot", "viz", "drawing learning curves")

    runs, baselines = load_runs(bset, results), run_baselines_if_done(bset, results)
    fig, axes = plt.subplots(1, len(bset.metrics), figsize=(5 * len(bset.metrics), 3.6), squeeze=False)
    for ax, metric in zip(axes[0], bset.metrics, strict=True):
        for mode, records in runs.items():
            curves = [curve(r, metric) for r in records]
            n = min(len(c[0]) for c in curves)
            values = np.array([c[1][:n] for c in curves])
            ax.plot(curves[0][0][:n], values.mean(axis=0), label=f"{mode} ({len(records)})")
            ax.fill_between(curves[0][0][:n], values.min(axis=0), values.max(axis=0), alpha=0.15)
        for i, (name, record) in enumerate(baselines.items()):
            ax.axhline(record["final"][metric], color=f"C{7 + i}", linestyle="--", label=name)
        if bset.anchor is not None and metric == bset.metrics[0]:
            what, mean, spread = bset.anchor
            ax.axhspan(mean - spread, mean + spread, color="0.5", alpha=0.12)
            ax.axhline(mean, color="0.3", linestyle=":", label=what)
        ax.set_title(f"{bset.env_id}: {metric}")
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def throughput(config: RunConfig) -> dict[str, float]:
    """Train ``config`` for its ``timesteps`` with no evaluations or checkpoints, in a temporary folder.

    Returns its training steps per second of wall clock (``wall``) and of the process's CPU time (``cpu``,
    which other processes on a shared machine disturb far less), and its policy's ``parameters``.

    Example:
        >>> rates = throughput(RunConfig("Ant-v5", obs="raw", timesteps=2048))  # doctest: +SKIP
        >>> sorted(rates)  # doctest: +SKIP
        ['cpu', 'parameters', 'wall']
    """
    config = dataclasses.replace(config, eval_freq=10**9, checkpoint_freq=10**9, final_episodes=1)
    with tempfile.TemporaryDirectory() as out:
        record = train(config, out, progress=False, log=lambda _: None)
    return {
        "wall": record["steps_per_second"],
        "cpu": record["steps_per_cpu_second"],
        "parameters": record["parameters"],
    }
