"""Cost of the contact head per step: ``ContactHead.predict`` at batch 1 and 64, and what it adds to a step.

    python benchmarks/contact_head.py --head b2

The process pins itself to one core and one torch thread. "predict" is the head alone on PI observations of
the B2 environment (tiling, the ConcatCNN forward pass, the marginals); the wrapper rows are steps per second
of ``pi_gym/B2-v0`` under ``PIObservation`` without and with ``contact_head``, side by side.
"""

from __future__ import annotations

import argparse
import os
import time

os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
os.environ["NUMBA_NUM_THREADS"] = "1"

import numpy as np  # noqa: E402
import torch  # noqa: E402

import pi_gym  # noqa: E402
from pi_gym.contact import ContactHead  # noqa: E402
from pi_gym.registration import LOCOMOTION_IDS  # noqa: E402

torch.set_num_threads(1)


def best_time(fn, repeats: int) -> float:
    """Best of five timings of ``repeats`` calls of ``fn``, in seconds per call."""
    fn()
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--head", default="b2")
    args = parser.parse_args()
    head = ContactHead.from_pretrained(args.head)
    robot = head.card["robots"][0]
    env_id = next(i for i, r in LOCOMOTION_IDS.items() if r == robot)
    plain = pi_gym.make(env_id, bounds=head.bounds(robot))
    obs, _ = plain.reset(seed=0)
    print(f"head {args.head!r} ({sum(p.numel() for p in head.model.parameters())} parameters), torch "
          f"{torch.__version__}, 1 thread")  # fmt: skip
    print("| batch | predict per call | per env |")
    print("|---:|---:|---:|")
    for batch in (1, 64):
        batched = {k: np.repeat(v[None], batch, axis=0) for k, v in obs.items()}
        seconds = best_time(lambda b=batched: head.predict(b), max(2000 // batch, 20))
        print(f"| {batch} | {seconds * 1e6:.0f} us | {seconds / batch * 1e6:.0f} us |")
    with_head = pi_gym.make(env_id, contact_head=head)
    actions = [plain.action_space.sample() for _ in range(200)]
    rows = []
    for name, env in (("PIObservation", plain), ("PIObservation + contact head", with_head)):
        env.reset(seed=0)
        it = iter(range(10**9))

        def step(env=env, it=it) -> None:
            _, _, terminated, truncated, _ = env.step(actions[next(it) % len(actions)])
            if terminated or truncated:
                env.reset()

        rows.append((name, 1.0 / best_time(step, 300)))
    print(f"\n| {env_id} | steps/s | µs per step |")
    print("|---|---:|---:|")
    for name, rate in rows:
        print(f"| {name} | {rate:.0f} | {1e6 / rate:.0f} |")
    print(f"\nthe head adds {1e6 / rows[1][1] - 1e6 / rows[0][1]:.0f} µs per step")


if __name__ == "__main__":
    main()
