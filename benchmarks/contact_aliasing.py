"""Foot contacts at the physics rate against the sample rate: how many lift-offs are shorter than a sample.

A dataset labels each sample with the contacts at its instant (``info["contact"]`` after the env step's last
physics step). Where a foot hops for less than a sample period, a label is a sample of a faster signal: the
hop is in the labels when an instant falls inside it, at a time no sample of the signals marks. This script
holds a standing robot as ``pi-gym collect --behaviour`` does (``stand``, ``perturb``: a new random joint
offset every 20 ms and random pushes), but steps the env one physics step at a time, so it sees every
contact change, and samples the contacts every ``--sample-dt`` as a dataset at that rate would. Per robot,
env settings (each controller's), behaviour and sample period, it prints the share of foot samples in the
air, lift-offs per foot and second at the physics rate and as the samples see them, the share of the
airborne spells shorter than a sample period, the share of the airborne foot samples that lie in such a
spell (labels a model at that rate would have to guess) and how high such a spell lifts the foot (the median
of its highest point: the bottom of the foot's sphere above the flat ground), and the share of foot samples
in the air and higher than ``--clearance``: the labels of a contact that counts a foot below it as down.

    python benchmarks/contact_aliasing.py --robots go1,b2 --episodes 4
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from numpy.typing import NDArray

from pi_gym.datasets.aliasing import aliasing
from pi_gym.datasets.behaviours import Pusher, get_behaviour
from pi_gym.envs import ROBOTS, LocomotionEnv, controller_env_kwargs


def contacts_at_physics_rate(
    robot: str, controller: str, behaviour: str, episodes: int, seconds: float, seed: int
) -> tuple[list[NDArray[np.bool_]], list[NDArray[np.float64]], float]:
    """Per episode, at every physics step, the contacts ``(T, 4)`` and the feet's heights ``(T, 4)``.

    A height is the bottom of the foot's sphere above the flat ground (m; below zero where it sinks in),
    measured as the env measures it (``LocomotionEnv.foot_radius`` under the foot body's origin).
    Also returns the physics step (s).
    """
    settings = controller_env_kwargs(controller)
    probe = LocomotionEnv(robot, **settings)  # the robot's physics step, from its model
    env = LocomotionEnv(robot, **{**settings, "control_dt": probe.model.opt.timestep})
    probe.close()
    how = get_behaviour(behaviour)
    hold = how.hold_steps(env)  # each joint offset held its 20 ms, as a dataset's behaviour holds it
    feet, radii = env.foot_bodies, np.asarray(env.foot_radius)
    runs, heights = [], []
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        rng = np.random.default_rng([seed + episode, 1])
        pusher, contact, height = Pusher(env, how, rng), [], []
        for step in range(round(seconds / env.dt)):
            if step % hold == 0:
                action = how.action(env, rng)
            pusher.step()
            _, _, terminated, truncated, info = env.step(action)
            contact.append(info["contact"])
            height.append(env.data.xpos[feet, 2] - radii)
            if terminated or truncated:
                break
        runs.append(np.array(contact))
        heights.append(np.array(height))
    env.close()
    return runs, heights, env.dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument(
        "--controllers", default="mpc", help="whose env settings (both hold a pose at the same gains)"
    )
    parser.add_argument("--behaviours", default="stand,perturb")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument(
        "--sample-dt", default="0.02,0.01,0.004", help="comma-separated sample periods of a dataset (s)"
    )
    parser.add_argument("--seed", type=int, default=2000)
    parser.add_argument(
        "--clearance", type=float, default=0.002, help="height (m) under which a foot in the air counts down"
    )
    parser.add_argument("--json", action="store_true", help="print the rows as one JSON line")
    args = parser.parse_args()
    rows = []
    for robot in args.robots.split(","):
        for controller in args.controllers.split(","):
            for behaviour in args.behaviours.split(","):
                runs, heights, dt = contacts_at_physics_rate(
                    robot, controller, behaviour, args.episodes, args.seconds, args.seed
                )
                for period in map(float, args.sample_dt.split(",")):
                    every = round(period / dt)
                    rows.append({"robot": robot, "controller": controller, "behaviour": behaviour,
                                 "physics_dt": dt, "sample_dt": every * dt,
                                 **aliasing(runs, heights, every, dt, args.clearance)})  # fmt: skip
    if args.json:
        print(json.dumps(rows))
        return
    print("| robot | env of | behaviour | sample period | foot samples in the air | lift-offs per foot-s "
          "(physics) | lift-offs per foot-s (samples) | spells in the air < 1 sample | airborne samples in "
          f"such a spell | the spell's top | in the air, > {1000 * args.clearance:g} mm |")  # fmt: skip
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['robot']} | {r['controller']} | {r['behaviour']} | {1000 * r['sample_dt']:.0f} ms | "
            f"{100 * r['airborne_share']:.1f} % | "
            f"{r['lift_offs_per_foot_s']:.1f} | {r['sampled_lift_offs_per_foot_s']:.1f} | "
            f"{100 * r['spells_shorter_than_a_sample']:.0f} % | "
            f"{100 * r['airborne_samples_in_shorter_spells']:.0f} % | "
            f"{r['shorter_spells_median_top_mm']:.2f} mm | "
            f"{100 * r['airborne_share_above_clearance']:.1f} % |"
        )


if __name__ == "__main__":
    main()
