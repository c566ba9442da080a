"""Add the pretrained contact head to an environment and compare its estimate with the simulator's truth.

Run ``python examples/contact_head.py`` (B2 trotting on uneven ground under the MPC controller, the bundled
``b2`` head) or ``--gait crawl --friction 0.2``, ``--controller reference``, another robot and head
(``--robot mini_cheetah --head quadrupeds-mlp``). Writes ``<robot>_contact_head.png`` into ``--out``
(``runs/examples``; ``--out docs/images`` for the docs): per foot, the true contacts (grey) and the head's
P(contact).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import pi_gym
from pi_gym.envs import CONTROLLERS, LocomotionEnv, controller_env_kwargs, make_controller
from pi_gym.signals import DEFAULT_NOISE

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--robot", default="b2", help="a robot of pi_gym.envs.LocomotionEnv")
parser.add_argument("--head", default="b2", help="a bundled head of that robot, or a train-contact directory")
parser.add_argument("--controller", default="mpc", choices=list(CONTROLLERS))
parser.add_argument("--gait", default="trot")
parser.add_argument("--terrain", default="uneven")
parser.add_argument("--friction", type=float, default=1.0)
parser.add_argument("--seconds", type=float, default=4.0)
parser.add_argument("--seed", type=int, default=3)
parser.add_argument("--out", type=Path, default=Path("runs/examples"), help="output folder")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# 1. The robot's environment, with sensor noise as in the dataset, wrapped so that observations are PIs plus
#    the head's per-foot contact probabilities ("contact"). A PI head brings its own bounds; a head
#    normalized per robot (quadrupeds-mlp) is made for the env's robot.
base = LocomotionEnv(args.robot, terrain=args.terrain, friction=args.friction, command=(0.5, 0.0, 0.0),
                     noise=DEFAULT_NOISE, **controller_env_kwargs(args.controller))  # fmt: skip
env = pi_gym.PIObservation(base, contact_head=args.head)
obs, info = env.reset(seed=args.seed)
controller = make_controller(args.controller, base, args.gait)

# 2. Walk: keep the head's estimate and the simulator's ground truth.
estimate, truth = [], []
for _ in range(round(args.seconds / base.dt)):
    obs, reward, terminated, truncated, info = env.step(controller.action())
    estimate.append(obs["contact"])
    truth.append(info["contact"])
    if terminated or truncated:
        break
estimate, truth = np.array(estimate), np.array(truth)
accuracy = ((estimate > 0.5) == truth).mean(axis=0)
print("per-foot accuracy:", dict(zip(env.contact_head.legs, accuracy.round(3).tolist(), strict=True)))

# 3. The timeline: grey where the foot is on the ground, the line is the head's P(contact).
time = np.arange(len(truth)) * base.dt
fig, axes = plt.subplots(4, 1, figsize=(8, 4.5), sharex=True)
for i, (ax, leg) in enumerate(zip(axes, env.contact_head.legs, strict=True)):
    ax.fill_between(time, 0, truth[:, i], step="post", color="0.8", label="true contact")
    ax.plot(time, estimate[:, i], color="C0", lw=1.2, label="P(contact)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel(f"{leg}\n{accuracy[i]:.0%}", rotation=0, labelpad=18, va="center")
    ax.set_yticks([])
axes[0].set_title(
    f"{args.robot} {args.gait} ({args.controller}), {args.terrain} ground, friction {args.friction}: "
    f"head {args.head!r}"
)
axes[0].legend(loc="upper right", ncol=2, fontsize=7)
axes[-1].set_xlabel("time [s]")
fig.tight_layout()
plot = args.out / f"{args.robot}_contact_head.png"
fig.savefig(plot, dpi=110)
print(f"wrote {plot}")
