"""Steps per second of Ant-v5, raw against PI-wrapped, for one env and for a batch of sub-environments.

    python benchmarks/wrapper.py            # table
    python benchmarks/wrapper.py --json     # table, then the figures as JSON on the last line

The process pins itself to one core, so "per env" figures compare the same amount of CPU. The vector rows
use Gymnasium's SyncVectorEnv: raw sub-environments against ProprioObservation sub-environments whose samples
PIVectorObservation encodes in one batched call.
"""

from __future__ import annotations

import argparse
import itertools
import json

from measure import one_core, seconds_per_call

one_core()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import pi_gym  # noqa: E402

ENV_ID = "Ant-v5"


def steps_per_second(env, actions: np.ndarray, seconds: float) -> float:
    """Best of three timings of ``env.step`` over ``actions``, in env steps per second."""
    env.reset(seed=0)
    cycle = itertools.cycle(actions)
    return getattr(env, "num_envs", 1) / seconds_per_call(lambda: env.step(next(cycle)), seconds)


def main() -> None:
    """Measure raw and wrapped throughput side by side and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n = args.num_envs
    single = rng.uniform(-1, 1, (50, 8)).astype(np.float32)
    batch = rng.uniform(-1, 1, (50, n, 8)).astype(np.float32)

    # episodes are long enough that no reset happens while timing (resets cost the same either way)
    kwargs = {"max_episode_steps": 10**9, "terminate_when_unhealthy": False}
    raw = steps_per_second(gym.make(ENV_ID, **kwargs), single, args.seconds)
    wrapped = steps_per_second(pi_gym.make(ENV_ID, env_kwargs=kwargs), single, args.seconds)
    raw_vec = steps_per_second(gym.make_vec(ENV_ID, n, **kwargs), batch, args.seconds)
    wrapped_vec = steps_per_second(pi_gym.make_vec(ENV_ID, n, env_kwargs=kwargs), batch, args.seconds)

    print(f"{ENV_ID}: environment steps per second on one core (18 triplet PIs per env step)")
    print()
    print("| setting | raw | PI-wrapped | wrapped / raw |")
    print("|---|---:|---:|---:|")
    print(f"| 1 env (PIObservation) | {raw:.0f} | {wrapped:.0f} | {wrapped / raw:.0%} |")
    print(f"| {n} envs (SyncVectorEnv + PIVectorObservation), per env | {raw_vec:.0f} | {wrapped_vec:.0f} | "
          f"{wrapped_vec / raw_vec:.0%} |")  # fmt: skip
    if args.json:
        print(json.dumps({"raw_1": raw, "wrapped_1": wrapped, "ratio_1": wrapped / raw, f"raw_{n}": raw_vec,
                          f"wrapped_{n}": wrapped_vec, f"ratio_{n}": wrapped_vec / raw_vec}))  # fmt: skip


if __name__ == "__main__":
    main()
