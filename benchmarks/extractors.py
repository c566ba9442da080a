"""Architecture sweep of ``PIExtractor`` for CPU training: forward + backward per sample, and PPO throughput.

    python benchmarks/extractors.py                 # forward + backward per sample, batch 64, one thread
    python benchmarks/extractors.py --ppo           # and PPO env steps/s of each against the raw MLP

Every candidate is a ``PIExtractor`` configuration on the PI observation of ``--env`` (Ant-v5: six signals,
18 tiles of 3 x 20 x 20). The forward + backward time is one Adam step of the extractor on a batch of 64
random observations, in CPU time of the one thread (on a shared machine wall-clock time also counts the other
processes), averaged over ``--reps`` steps after two warm-up steps; candidates are measured in turn,
``--rounds`` times, and the median is printed. ``--ppo`` trains one default
PPO rollout (``--n-envs`` × 2048 steps and its updates) per candidate next to the raw-observation MLP
(:func:`pi_gym.policies.benchmark.throughput`), except for ``concat``, whose rollout takes minutes
(``--ppo-concat`` includes it).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np
import torch

import pi_gym
from pi_gym.policies import PIExtractor
from pi_gym.policies.benchmark import throughput
from pi_gym.policies.train import RunConfig

CANDIDATES: dict[str, dict[str, Any]] = {
    "concat (TileEncoder: 3x3 convs, GroupNorm, max-pool; 3x3 fusion)": {"encoder": "concat"},
    "patch 4, 16 channels, fusion 32": {"channels": [16], "fusion": 32, "patch": 4},
    "patch 4, 8 channels, fusion 16": {"channels": [8], "fusion": 16, "patch": 4},
    "patch 5, 16 channels, fusion 32": {"channels": [16], "fusion": 32, "patch": 5},
    "patch 5, 16 channels, fusion 16 (the default)": {},
    "patch 5, 8 channels, fusion 16": {"channels": [8], "fusion": 16, "patch": 5},
    "patch 10, 16 channels, fusion 32": {"channels": [16], "fusion": 32, "patch": 10},
}
"""Candidate ``features_extractor_kwargs``; the default is ``PIExtractor()``'s."""


def step_time(extractor: PIExtractor, batch: dict[str, torch.Tensor], reps: int) -> float:
    """CPU seconds per sample of one forward + backward + Adam step (one thread: CPU time is its cost)."""
    optimizer = torch.optim.Adam(extractor.parameters())
    for i in range(reps + 2):
        if i == 2:
            start = time.process_time()
        optimizer.zero_grad()
        extractor(batch).square().mean().backward()
        optimizer.step()
    return (time.process_time() - start) / reps / len(next(iter(batch.values())))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Ant-v5")
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--ppo", action="store_true", help="also PPO env steps/s of each candidate")
    parser.add_argument("--ppo-concat", action="store_true", help="--ppo, and concat's PPO env steps/s too")
    parser.add_argument("--n-envs", type=int, default=4)
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = pi_gym.make(args.env)
    space = env.observation_space
    rng = np.random.default_rng(0)
    batch = {
        k: torch.as_tensor(rng.integers(0, 256, (args.batch, *s.shape)), dtype=torch.float32) / 255
        for k, s in space.spaces.items()
    }
    extractors = {name: PIExtractor(space, **kwargs) for name, kwargs in CANDIDATES.items()}
    times: dict[str, list[float]] = {name: [] for name in CANDIDATES}
    for _ in range(args.rounds):
        for name, extractor in extractors.items():
            times[name].append(step_time(extractor, batch, args.reps))
    rates: dict[str, float] = {}
    if args.ppo or args.ppo_concat:
        base = RunConfig(args.env, obs="raw", n_envs=args.n_envs, timesteps=args.n_envs * 2048)
        configs = {"raw": base}
        for name, kwargs in CANDIDATES.items():
            if kwargs.get("encoder") != "concat" or args.ppo_concat:
                policy = {"features_extractor_kwargs": kwargs}
                configs[name] = dataclasses.replace(base, obs="pi", algo_kwargs={"policy_kwargs": policy})
        rates = {name: throughput(config) for name, config in configs.items()}
        print(f"raw MLP: {rates['raw']['cpu']:.0f} env steps per CPU second", flush=True)
    print(
        "| extractor | parameters | forward + backward per sample (CPU µs) | PPO steps per CPU s | of raw |"
    )
    print("|---|---:|---:|---:|---:|")
    base = np.median(times[next(iter(CANDIDATES))])
    for name, extractor in extractors.items():
        t = np.median(times[name])
        n = sum(p.numel() for p in extractor.parameters())
        cpu = {k: r["cpu"] for k, r in rates.items()}
        ppo = f"{cpu[name]:.0f} | {cpu[name] / cpu['raw']:.2f}" if name in cpu else "- | -"
        print(f"| {name} | {n:,} | {t * 1e6:.0f} ({base / t:.1f}x) | {ppo} |")


if __name__ == "__main__":
    main()
