"""PPO on raw, stacked and PI observations at an equal budget of environment steps: returns and throughput.

    python benchmarks/rl.py --envs Ant-v5,pi_gym/B2-v0 --timesteps 1000000 --seeds 0,1,2

Every (env, observation, seed) is one ``pi-gym train`` run in ``--out`` (finished runs are skipped, so the
script resumes). ``pi+contact`` needs a contact head for the env's robot and runs on the B2 env only. The B2
env tracks one fixed command (0.5 m/s forward), so that no observation lacks the command. Prints the table of
final returns (mean +- std over seeds of each run's final 10-episode evaluation) and environment steps per
second, and writes the learning curves (``EvalCallback`` evaluations) to ``--plot``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pi_gym.policies.train import RunConfig, train

ENV_KWARGS = {"pi_gym/B2-v0": {"command": [0.5, 0.0, 0.0]}}
CONTACT = ("pi_gym/B2-v0",)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", default="Ant-v5,pi_gym/B2-v0")
    parser.add_argument("--obs", default="raw,stack,pi,pi+contact")
    parser.add_argument("--timesteps", type=int, default=1_000_000)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--eval-freq", type=int, default=50_000)
    parser.add_argument("--out", default="runs/rl")
    parser.add_argument("--plot", default="docs/images/rl_curves.png")
    args = parser.parse_args()
    envs, modes = args.envs.split(","), args.obs.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    records: dict[tuple[str, str], list[dict]] = {}
    for env_id in envs:
        for obs in modes:
            if obs == "pi+contact" and env_id not in CONTACT:
                continue
            for seed in seeds:
                out = Path(args.out) / f"{env_id.replace('/', '_')}-{obs}-{seed}"
                if not (out / "run.json").is_file():
                    config = RunConfig(
                        env_id, obs=obs, timesteps=args.timesteps, seed=seed, n_envs=args.n_envs,
                        env_kwargs=ENV_KWARGS.get(env_id, {}), eval_freq=args.eval_freq, eval_episodes=10,
                    )  # fmt: skip
                    train(config, out, progress=False)
                record = json.loads((out / "run.json").read_text())
                curve = np.load(out / "evaluations.npz")
                record["curve"] = (curve["timesteps"], curve["results"].mean(axis=1))
                records.setdefault((env_id, obs), []).append(record)

    print(f"| env | observation | final return (mean +- std over {len(seeds)} seeds) | env steps/s |")
    print("|---|---|---:|---:|")
    for (env_id, obs), runs in records.items():
        finals = [r["final"]["mean_return"] for r in runs]
        rate = np.mean([r["steps_per_second"] for r in runs])
        print(f"| {env_id} | {obs} | {np.mean(finals):.1f} +- {np.std(finals):.1f} | {rate:.0f} |")

    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.5), squeeze=False)
    for ax, env_id in zip(axes[0], envs, strict=True):
        for (e, obs), runs in records.items():
            if e != env_id:
                continue
            steps = runs[0]["curve"][0]
            values = np.array([r["curve"][1][: len(steps)] for r in runs])
            ax.plot(steps, values.mean(axis=0), label=obs)
            ax.fill_between(steps, values.min(axis=0), values.max(axis=0), alpha=0.2)
        ax.set_title(f"PPO on {env_id}")
        ax.set_xlabel("environment steps")
        ax.set_ylabel("evaluation return")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=110)
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
