"""Fall rates and velocity tracking of the reference gaits, per robot, gait, terrain and friction.

    python benchmarks/gaits.py                       # every robot, 10 episodes of 20 s per setting
    python benchmarks/gaits.py --robots b2 --episodes 20 --json

Each episode draws a command from the default command range and walks for 20 s (or until a fall). The
velocity errors compare each episode's mean base velocity (after its first second) with its command.
"""

from __future__ import annotations

import argparse
import itertools
import json

import numpy as np

from pi_gym.envs import ROBOTS, LocomotionEnv
from pi_gym.envs.gaits import GAITS, GaitController

CONDITIONS = (("flat", 1.0), ("uneven", 1.0), ("stairs", 1.0), ("flat", 0.2))


def evaluate(robot: str, gait: str, terrain: str, friction: float, episodes: int, steps: int) -> dict:
    """Falls, time walked and mean absolute velocity error over ``episodes`` episodes."""
    env = LocomotionEnv(robot, terrain=terrain, friction=friction, action_scale=1.0)
    falls, walked, errors = 0, 0.0, []
    for episode in range(episodes):
        env.reset(seed=episode)
        controller = GaitController(env, gait)
        velocities = []
        for step in range(steps):
            _, _, terminated, _, _ = env.step(controller.action())
            rot = env.data.xmat[env.base_body].reshape(3, 3)
            if step * env.dt >= 1.0:  # after the first second
                velocities.append(np.r_[(rot.T @ env.data.qvel[:3])[:2], env.data.qvel[5]])
            walked += env.dt
            if terminated:
                falls += 1
                break
        if velocities:
            errors.append(np.abs(np.mean(velocities, axis=0) - env.command))
    error = np.mean(errors, axis=0)
    return {
        "robot": robot,
        "gait": gait,
        "terrain": terrain,
        "friction": friction,
        "episodes": episodes,
        "falls": falls,
        "fall_rate": falls / episodes,
        "minutes": walked / 60,
        "error_vx": error[0],
        "error_vy": error[1],
        "error_yaw": error[2],
    }


def main() -> None:
    """Evaluate every requested setting and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument("--gaits", default=",".join(GAITS))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = []
    print(
        "| robot | gait | terrain | friction | episodes | falls | fall rate | vx error m/s | vy error m/s"
        " | yaw rate error rad/s |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for robot, gait, (terrain, friction) in itertools.product(
        args.robots.split(","), args.gaits.split(","), CONDITIONS
    ):
        row = evaluate(robot, gait, terrain, friction, args.episodes, round(args.seconds / 0.02))
        rows.append(row)
        print(
            f"| {robot} | {gait} | {terrain} | {friction} | {row['episodes']} | {row['falls']} | "
            f"{row['fall_rate']:.0%} | "
            f"{row['error_vx']:.2f} | {row['error_vy']:.2f} | {row['error_yaw']:.2f} |",
            flush=True,
        )
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
