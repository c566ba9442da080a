"""Speed of the convex-MPC controller: env throughput against the reference gait, and the QP back-ends.

    python benchmarks/mpc.py                      # b2 trot, both tables
    python benchmarks/mpc.py --robots b2,go1 --seconds 4 --json   # docs/performance.md

Throughput: simulated seconds per wall-clock second of an env driven by each controller (controller and env
step together), trotting at 0.5 m/s on flat ground, pinned to one core, the two controllers alternated in
three rounds (best round kept) so that load on the machine hits both alike. Solvers: the same episode driven
with each QP back-end of :data:`pi_gym.envs.mpc.SOLVERS`; the solve time includes building the QP.
"""

from __future__ import annotations

import argparse
import json
import time

from measure import one_core

one_core()

import numpy as np  # noqa: E402

from pi_gym.envs import LocomotionEnv, controller_env_kwargs, make_controller  # noqa: E402
from pi_gym.envs.mpc import SOLVERS  # noqa: E402


def drive(controller: str, robot: str, seconds: float, **options) -> tuple[float, object]:
    """Simulated seconds per wall second of ``seconds`` of trotting, and the controller."""
    env = LocomotionEnv(robot, command=(0.5, 0.0, 0.0), **controller_env_kwargs(controller))
    env.reset(seed=0)
    policy = make_controller(controller, env, "trot", **options)
    steps = round(seconds / env.dt)
    start = time.perf_counter()
    for _ in range(steps):
        if env.step(policy.action())[2]:
            env.reset(seed=0)
            policy.reset()
    return steps * env.dt / (time.perf_counter() - start), policy


def throughput(robot: str, seconds: float) -> dict:
    """Best-of-three simulated seconds per second for both controllers, alternated."""
    rates = {"reference": 0.0, "mpc": 0.0}
    times: list[float] = []
    for _ in range(3):
        for name in rates:
            rate, policy = drive(name, robot, seconds)
            rates[name] = max(rates[name], rate)
            if name == "mpc":
                times += policy.mpc.solve_times
    ms = np.asarray(times) * 1e3
    return {"robot": robot, "reference_sim_s_per_s": rates["reference"], "mpc_sim_s_per_s": rates["mpc"],
            "ratio": rates["mpc"] / rates["reference"], "solve_ms_median": float(np.median(ms)),
            "solve_ms_p99": float(np.percentile(ms, 99))}  # fmt: skip


def solvers(robot: str, seconds: float) -> list[dict]:
    """Solve times and failures of each back-end driving the same episode."""
    rows = []
    for name in SOLVERS:
        _, policy = drive("mpc", robot, seconds, solver=name)
        ms = np.asarray(policy.mpc.solve_times) * 1e3
        rows.append({"robot": robot, "solver": name, "solves": len(ms), "failures": policy.mpc.failures,
                     "median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))})  # fmt: skip
    return rows


def main() -> None:
    """Measure and print both tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="b2")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    speed = [throughput(r, args.seconds) for r in args.robots.split(",")]
    print(
        "| robot | reference gait, sim s / s | MPC, sim s / s | MPC / reference | MPC solve median ms"
        " | p99 ms |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for r in speed:
        print(f"| {r['robot']} | {r['reference_sim_s_per_s']:.1f} | {r['mpc_sim_s_per_s']:.1f} | "
              f"{r['ratio']:.2f} | {r['solve_ms_median']:.2f} | {r['solve_ms_p99']:.2f} |")  # fmt: skip
    print()
    table = [row for r in args.robots.split(",") for row in solvers(r, args.seconds)]
    print("| robot | solver | solves | failures | median ms | p99 ms |")
    print("|---|---|---:|---:|---:|---:|")
    for r in table:
        print(f"| {r['robot']} | {r['solver']} | {r['solves']} | {r['failures']} | {r['median_ms']:.2f} | "
              f"{r['p99_ms']:.2f} |")  # fmt: skip
    if args.json:
        print(json.dumps({"throughput": speed, "solvers": table}))


if __name__ == "__main__":
    main()
