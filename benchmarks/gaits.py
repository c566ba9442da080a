"""Falls, foot slip and velocity tracking of the locomotion controllers per robot, gait, terrain, friction.

    python benchmarks/gaits.py                                  # both controllers, every robot, 10 episodes
    python benchmarks/gaits.py --robots b2 --controllers mpc --episodes 100 --conditions flat:1.0 --json
    python benchmarks/gaits.py --set force_weight=1.0           # an MPCController argument, for tuning

Each episode draws a command from the default command range and walks for 20 s (or until a fall). The
velocity errors compare each episode's mean base velocity (after its first second) with its command; the
speed error is the norm of the x y error. A foot slips when it is in contact and its sole moves faster than
0.1 m/s horizontally (``info["foot_speed"]``); the slip fraction is over all foot-steps in contact, sampled
every 20 ms for both controllers; "at touchdown" is the part of it (of the same foot-steps) in a foot's first
sample in contact, while the landing's impact is still being stopped. The terrains are 16 m squares with
flat floor beyond, so the stairs' plateau ends in a 0.6 m cliff: the env truncates a stairs episode that
comes within 1 m of the edge (``info["left_terrain"]``), counted in ``left``, not as a fall. ``--workers``
runs settings in parallel processes.
"""

from __future__ import annotations

import argparse
import itertools
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from pi_gym.arguments import check_keywords
from pi_gym.datasets.statistics import SLIP_SPEED
from pi_gym.envs import ROBOTS, LocomotionEnv, controller_env_kwargs, make_controller
from pi_gym.envs.controllers import get_controller
from pi_gym.envs.gaits import GAITS

CONDITIONS = (("flat", 1.0), ("uneven", 1.0), ("stairs", 1.0), ("flat", 0.2))
SAMPLE_DT = 0.02


def evaluate(
    controller: str,
    robot: str,
    gait: str,
    terrain: str,
    friction: float,
    episodes: int,
    seconds: float,
    options: dict | None = None,
) -> dict:
    """Falls, slip, time walked and mean absolute velocity errors over ``episodes`` episodes."""
    env = LocomotionEnv(robot, terrain=terrain, friction=friction, **controller_env_kwargs(controller))
    every = round(SAMPLE_DT / env.dt)
    falls, left, walked, errors, contacts, slips, landing_slips, failures = 0, 0, 0.0, [], 0, 0, 0, 0
    for episode in range(episodes):
        env.reset(seed=episode)
        policy = make_controller(controller, env, gait, **(options or {}))
        velocities, touching = [], np.zeros(len(env.foot_bodies), bool)
        for step in range(round(seconds / env.dt)):
            _, _, terminated, truncated, info = env.step(policy.action())
            if step % every == every - 1:
                rot = env.data.xmat[env.base_body].reshape(3, 3)
                if step * env.dt >= 1.0:  # after the first second
                    velocities.append(np.r_[(rot.T @ env.data.qvel[:3])[:2], env.data.qvel[5]])
                slipping = info["contact"] & (info["foot_speed"] > SLIP_SPEED)
                contacts += int(info["contact"].sum())
                slips += int(slipping.sum())
                landing_slips += int((slipping & ~touching).sum())
                touching = info["contact"]
            walked += env.dt
            if terminated:
                falls += 1
                break
            if truncated:  # 1 m before the stairs' cliff (info["left_terrain"])
                left += 1
                break
        failures += getattr(policy, "info", dict)().get("mpc_failures", 0)
        if velocities:
            errors.append(np.abs(np.mean(velocities, axis=0) - env.command))
    error = (
        np.mean(errors, axis=0) if errors else np.full(3, np.nan)
    )  # nan: every episode fell in its first s
    return {
        "controller": controller,
        "robot": robot,
        "gait": gait,
        "terrain": terrain,
        "friction": friction,
        "episodes": episodes,
        "falls": falls,
        "fall_rate": falls / episodes,
        "left": left,
        "slip": slips / max(contacts, 1),
        "slip_touchdown": landing_slips / max(contacts, 1),
        "minutes": walked / 60,
        "error_vx": error[0],
        "error_vy": error[1],
        "error_speed": float(np.mean([np.hypot(*e[:2]) for e in errors])) if errors else np.nan,
        "error_yaw": error[2],
        "mpc_failures": failures,
    }


def _row(row: dict) -> str:
    return (
        f"| {row['controller']} | {row['robot']} | {row['gait']} | {row['terrain']} | {row['friction']} | "
        f"{row['episodes']} | {row['left']} | {row['falls']} | {row['fall_rate']:.0%} | {row['slip']:.1%} | "
        f"{row['slip_touchdown']:.1%} | "
        f"{row['error_vx']:.2f} | {row['error_vy']:.2f} | {row['error_speed']:.2f} | {row['error_yaw']:.2f} |"
    )


def main() -> None:
    """Evaluate every requested setting and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", default="mpc,reference")
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument("--gaits", default=",".join(GAITS))
    parser.add_argument(
        "--conditions", default=",".join(f"{t}:{f}" for t, f in CONDITIONS), help="terrain:friction,..."
    )
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], help="name=value, an MPCController argument")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    try:
        options = {k: float(v) for k, v in (s.split("=") for s in args.set)}
        conditions = [(t, float(f)) for t, f in (c.split(":") for c in args.conditions.split(","))]
    except ValueError:
        parser.error(f"--set takes name=number, --conditions terrain:friction,...; got {args.set}, "
                     f"{args.conditions!r}")  # fmt: skip
    try:
        check_keywords(get_controller("mpc"), options, what="--set", positional=2)
    except ValueError as err:
        parser.error(str(err))
    settings = [
        (controller, robot, gait, terrain, friction, args.episodes, args.seconds,
         options if controller == "mpc" else None)
        for robot, gait, (terrain, friction), controller in itertools.product(
            args.robots.split(","), args.gaits.split(","), conditions, args.controllers.split(",")
        )
    ]  # fmt: skip
    print(
        "| controller | robot | gait | terrain | friction | episodes | left | falls | fall rate | slip |"
        " at touchdown | vx error m/s | vy error m/s | speed error m/s | yaw rate error rad/s |"
    )
    print("|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    rows = []
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(evaluate, *zip(*settings, strict=True)):
            rows.append(row)
            print(_row(row), flush=True)
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
