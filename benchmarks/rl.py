"""PPO on raw, proprioceptive and PI observations at an equal budget of environment steps: returns, speed.

    python benchmarks/rl.py --set ant            # Ant-v5: raw, proprio-stack, pi; 3 seeds of 1 M steps
    python benchmarks/rl.py --report             # the table and the learning curves of the finished runs
    python benchmarks/rl.py --throughput --json  # PPO env steps/s, raw-observation MLP against PIPolicy

Every (env, observation, seed) is one ``pi-gym train`` run in a scratch folder (``--scratch``); when it
finishes, its small results — ``run.json`` and the evaluation curve ``curve.csv``, never a checkpoint — are
copied to ``--results`` (committed: ``benchmarks/results/rl/``), and runs found there are skipped, so the
script resumes; a run stopped half-way goes on from its last resume point in the scratch folder (saved every
``--eval-freq`` steps, see :func:`pi_gym.policies.train.train`). Training runs on one thread
(``torch.set_num_threads(1)``). ``--throughput`` trains one default PPO rollout (``n_envs x 2048`` steps
and its 10 epochs of updates) on raw and PI observations in turn, ``--repeats`` times, in one process, and
prints the median rates, so both share the machine's load:
env steps per wall-clock second, and per second of the process's CPU time (one thread, so on an idle
machine the two agree; on a loaded one the CPU time is what the work itself costs).
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pi_gym.policies.train import OBS_MODES, RunConfig, load_agent, make_env, same_config, train

RESULTS = Path(__file__).parent / "results" / "rl"
SETS: dict[str, dict[str, Any]] = {
    "ant": {"env_id": "Ant-v5", "env_kwargs": {}, "obs": ["raw", "proprio-stack", "pi"], "tracking": False},
    "b2": {
        "env_id": "pi_gym/B2-v0",
        "env_kwargs": {
            "terrain": "uneven",
            "friction": [0.2, 1.0],
            "action_type": "residual",
            "gait": "trot",
        },
        "obs": ["proprio", "proprio-stack", "pi", "pi+contact"],
        "tracking": True,
        "contact_head": "b2-v1",
    },
}
"""The benchmark's run sets: env, its keyword arguments (B2: random commands, the default), the observation
modes compared, whether runs are also scored on velocity tracking against the reference gait alone, and the
contact head of ``pi+contact`` (B2: ``b2-v1``, trained on the reference gait that the residual task walks;
the v2 head agrees with the simulator on 88 % of the reference gait's feet against v1's 95 %)."""


def tracking(agent: Any, env: Any, episodes: int) -> dict[str, float]:
    """Return, fall rate and velocity-tracking error of ``agent`` on a one-env ``VecEnv`` of a pi-gym robot.

    ``agent=None`` sends zero actions: with residual actions, the reference gait alone. The tracking error is
    the mean over steps of ``|v_xy - command_xy|`` (m/s, base frame); a fall is an episode that terminates
    before its time limit.
    """
    robot = env.get_attr("unwrapped")[0]
    returns, falls, errors, error = [], [], [], []
    obs = env.reset()
    while len(returns) < episodes:
        action = np.zeros((1, *env.action_space.shape)) if agent is None else agent.predict(obs, True)[0]
        obs, _, dones, infos = env.step(action)
        if dones[0]:  # the env has already been reset: its state is the next episode's
            returns.append(infos[0]["episode"]["r"])
            falls.append(not infos[0].get("TimeLimit.truncated", False))
            errors.append(float(np.mean(error)) if error else float("nan"))
            error = []
            continue
        d = robot.data
        v = d.xmat[robot.base_body].reshape(3, 3).T @ d.qvel[:3]
        error.append(float(np.linalg.norm(v[:2] - robot.command[:2])))
    return {"mean_return": float(np.mean(returns)), "fall_rate": float(np.mean(falls)),
            "tracking_error": float(np.nanmean(errors)), "episodes": episodes}  # fmt: skip


def throughput(configs: dict[str, RunConfig], repeats: int) -> dict[str, dict[str, float]]:
    """Median training env steps per wall second and per CPU second of each config (one thread).

    The configs run in turn, ``repeats`` times, so they share the machine's load.
    """
    torch.set_num_threads(1)
    rates: dict[str, list[tuple[float, float]]] = {name: [] for name in configs}
    for _ in range(repeats):
        for name, config in configs.items():
            with tempfile.TemporaryDirectory() as out:
                record = train(config, out, progress=False)
            rates[name].append((record["steps_per_second"], record["steps_per_cpu_second"]))
    return {
        name: {"wall": float(np.median([w for w, _ in r])), "cpu": float(np.median([c for _, c in r]))}
        for name, r in rates.items()
    }


def throughput_config(env_id: str, obs: str, n_envs: int, **algo_kwargs: Any) -> RunConfig:
    """One default PPO rollout of ``n_envs x 2048`` steps, no evaluation or checkpoint inside it."""
    return RunConfig(
        env_id, obs=obs, timesteps=2048 * n_envs, n_envs=n_envs, eval_freq=10**9, checkpoint_freq=10**9,
        eval_episodes=1, algo_kwargs=algo_kwargs,
    )  # fmt: skip


def run_set(
    name: str, modes: list[str], timesteps: int, seeds: list[int], n_envs: int, eval_freq: int, scratch: Path
) -> None:
    """Train every run of a set that has no results yet; copy each finished run's results to RESULTS."""
    spec = SETS[name]
    torch.set_num_threads(1)
    for obs in modes:
        for seed in seeds:
            done = RESULTS / name / f"{obs}-{seed}"
            if (done / "run.json").is_file():
                continue
            config = RunConfig(
                spec["env_id"], obs=obs, timesteps=timesteps, seed=seed, n_envs=n_envs, eval_episodes=10,
                env_kwargs=spec["env_kwargs"], eval_freq=eval_freq, checkpoint_freq=eval_freq,
                **({"contact_head": spec["contact_head"]} if obs == "pi+contact" else {}),
            )  # fmt: skip
            out = scratch / name / f"{obs}-{seed}"
            record = _finished(config, out) or train(config, out, progress=False, resume=True)
            done.mkdir(parents=True, exist_ok=True)
            if spec["tracking"]:
                agent, _, env = load_agent(out)
                record["tracking"] = tracking(agent, env, 10)
                reference = RESULTS / name / f"reference-{seed}.json"
                if not reference.is_file():
                    env = make_env(config, 1, seed + 20_000, training=False)
                    reference.write_text(json.dumps(tracking(None, env, 10), indent=1))
            curve = np.load(out / "evaluations.npz")
            with (done / "curve.csv").open("w", newline="") as f:
                writer = csv.writer(f)
                writer.writerow(["timesteps", "mean_return", "std_return", "mean_length"])
                for t, r, n in zip(curve["timesteps"], curve["results"], curve["ep_lengths"], strict=True):
                    writer.writerow([int(t), f"{r.mean():.3f}", f"{r.std():.3f}", f"{n.mean():.1f}"])
            (done / "run.json").write_text(json.dumps(record, indent=1))
            print(f"{name} {obs} seed {seed}: {record['final']['mean_return']:.1f}", flush=True)


def _finished(config: RunConfig, out: Path) -> dict[str, Any] | None:
    """The record of a run of ``config`` that finished training in ``out`` (its results not copied yet)."""
    path = out / "run.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    return record if same_config(config, record["config"]) else None


def _spread(values: list[float], digits: int = 1) -> str:
    """``mean +- std`` over seeds, or the one value of a single seed."""
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{np.mean(values):.{digits}f} +- {np.std(values):.{digits}f}"


def report(plot: Path) -> None:
    """Print the tables of finished runs (mean +- std over seeds) and write the learning curves to ``plot``.

    Sets scored on velocity tracking get a second table: tracking return, fall rate and error of each mode,
    and of the reference gait alone (``reference-<seed>.json``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in SETS if (RESULTS / n).is_dir()]
    fig, axes = plt.subplots(1, max(len(names), 1), figsize=(5.5 * max(len(names), 1), 3.6), squeeze=False)
    tracked: list[str] = []
    print("| env | observation | what it holds | seeds | final return (mean +- std, seeds) | env steps/s |")
    print("|---|---|---|---:|---:|---:|")
    for ax, name in zip(axes[0], names, strict=False):
        spec = SETS[name]
        for obs in spec["obs"]:
            records, curves = _finished(name, obs)
            if not records:
                continue
            finals = [r["final"]["mean_return"] for r in records]
            rate = np.mean([r["steps_per_second"] for r in records])
            print(
                f"| {spec['env_id']} | `{obs}` | {OBS_MODES[obs]} | {len(records)} | {_spread(finals)} | "
                f"{rate:.0f} |"
            )
            if spec["tracking"]:
                scores = [r["tracking"] for r in records]
                tracked.append(f"| {spec['env_id']} | `{obs}` | {len(records)} | " + _tracking_cells(scores))
            n = min(len(c) for c in curves)
            values = np.array([c["mean_return"][:n] for c in curves])
            label = f"{obs} ({len(records)} seed{'s' * (len(records) > 1)})"
            ax.plot(curves[0]["timesteps"][:n], values.mean(axis=0), label=label)
            ax.fill_between(curves[0]["timesteps"][:n], values.min(axis=0), values.max(axis=0), alpha=0.2)
        if spec["tracking"]:
            references = [
                json.loads(p.read_text()) for p in sorted((RESULTS / name).glob("reference-*.json"))
            ]
            if references:
                level = np.mean([r["mean_return"] for r in references])
                ax.axhline(level, color="grey", linestyle="--", label="reference gait alone")
                tracked.append(
                    f"| {spec['env_id']} | reference gait alone | {len(references)} | "
                    + _tracking_cells(references)
                )
        ax.set_title(f"PPO on {spec['env_id']}")
        ax.set_xlabel("environment steps")
        ax.set_ylabel("evaluation return (10 episodes)")
        ax.legend(fontsize=8)
    if tracked:
        print()
        print("| env | policy | seeds | return (10 episodes) | fall rate | tracking error (m/s) |")
        print("|---|---|---:|---:|---:|---:|")
        print("\n".join(tracked))
    fig.tight_layout()
    fig.savefig(plot, dpi=110)
    print(f"wrote {plot}")


def _finished(name: str, obs: str) -> tuple[list[dict[str, Any]], list[Any]]:
    """The run records and evaluation curves of the finished runs of one set and mode, by seed."""
    runs = [
        p
        for p in sorted((RESULTS / name).glob(f"{obs}-*/run.json"))
        if p.parent.name.rsplit("-", 1)[0] == obs
    ]
    records = [json.loads(p.read_text()) for p in runs]
    curves = [np.genfromtxt(p.parent / "curve.csv", delimiter=",", names=True) for p in runs]
    return records, curves


def _tracking_cells(scores: list[dict[str, float]]) -> str:
    """The return, fall-rate and tracking-error cells of a tracking table row."""
    return (
        f"{_spread([s['mean_return'] for s in scores])} | {_spread([s['fall_rate'] for s in scores], 2)} | "
        f"{_spread([s['tracking_error'] for s in scores], 2)} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=list(SETS), help="train the runs of this set that are not done")
    parser.add_argument("--only", help="comma-separated observation modes of --set (default: all of them)")
    parser.add_argument("--timesteps", type=int, default=1_000_000)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--n-envs", type=int, default=4)
    parser.add_argument("--eval-freq", type=int, default=50_000)
    parser.add_argument("--scratch", type=Path, default=Path(tempfile.gettempdir()) / "pi_gym_rl")
    parser.add_argument("--report", action="store_true", help="print the table and write --plot")
    parser.add_argument("--plot", type=Path, default=Path(tempfile.gettempdir()) / "rl_curves.png")
    parser.add_argument("--throughput", action="store_true", help="measure PPO env steps/s, raw against pi")
    parser.add_argument("--env", default="Ant-v5", help="env of --throughput")
    parser.add_argument("--repeats", type=int, default=2, help="alternating repeats of --throughput")
    parser.add_argument("--json", action="store_true", help="print --throughput as JSON")
    args = parser.parse_args()
    if args.throughput:
        configs = {k: throughput_config(args.env, k, args.n_envs) for k in ("raw", "pi")}
        rates = throughput(configs, args.repeats)
        raw, pi = rates["raw"], rates["pi"]
        result = {
            "env": args.env, "n_envs": args.n_envs, "repeats": args.repeats,
            "raw_steps_per_s": raw["wall"], "pi_steps_per_s": pi["wall"],
            "pi_over_raw": pi["wall"] / raw["wall"],
            "raw_steps_per_cpu_s": raw["cpu"], "pi_steps_per_cpu_s": pi["cpu"],
            "pi_over_raw_cpu": pi["cpu"] / raw["cpu"],
        }  # fmt: skip
        print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    if args.set:
        seeds = [int(s) for s in args.seeds.split(",")]
        modes = args.only.split(",") if args.only else SETS[args.set]["obs"]
        run_set(args.set, modes, args.timesteps, seeds, args.n_envs, args.eval_freq, args.scratch)
    if args.report:
        report(args.plot)


if __name__ == "__main__":
    main()
