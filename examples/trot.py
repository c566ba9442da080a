"""Walk a robot with the reference trot and look at it: a rendered GIF and a contact timeline.

Run ``python examples/trot.py`` (go1 on uneven ground) or ``python examples/trot.py --robot b2 --gait crawl``.
Rendering needs an offscreen OpenGL backend (EGL is tried by default); without one only the plot is written.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pi_gym.envs import LocomotionEnv
from pi_gym.envs.gaits import GaitController

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--robot", default="go1")
parser.add_argument("--gait", default="trot")
parser.add_argument("--terrain", default="uneven")
parser.add_argument("--seconds", type=float, default=3.0)
parser.add_argument("--out", type=Path, default=Path("runs/examples"), help="output folder")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# 1. The environment and the controller: walk forward at 0.6 m/s while turning slightly.
env = LocomotionEnv(args.robot, terrain=args.terrain, command=(0.6, 0.0, 0.1), action_scale=1.0,
                    render_mode="rgb_array")  # fmt: skip
env.reset(seed=0)
controller = GaitController(env, args.gait)

# 2. Walk, keeping the contacts, the feet heights (from the foot-position signal) and a frame every 3 steps.
feet = env.layout.slices()["foot_pos"]
contacts, heights, frames = [], [], []
try:
    env.render()
    can_render = True
except Exception as err:  # no OpenGL backend on this machine
    print(f"no rendering ({err}); writing the plot only")
    can_render = False
for step in range(round(args.seconds / env.dt)):
    obs, reward, terminated, truncated, info = env.step(controller.action())
    contacts.append(info["contact"])
    heights.append(info["clean_proprio"][feet].reshape(4, 3)[:, 2])
    if can_render and step % 3 == 0:
        frames.append(env.render())
    if terminated:
        print(f"fell after {step * env.dt:.1f} s")
        break
contacts, heights = np.array(contacts), np.array(heights)
time = np.arange(len(contacts)) * env.dt

# 3. The contact timeline (black: foot on the ground) and the feet heights below the base.
legs = [leg.name for leg in env.layout.morphology.legs]
fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
top.imshow(contacts.T, aspect="auto", cmap="Greys", interpolation="nearest",
           extent=(0, time[-1] + env.dt, len(legs) - 0.5, -0.5))  # fmt: skip
top.set_yticks(range(len(legs)), legs)
top.set_title(f"{args.robot} {args.gait} on {args.terrain} ground: foot contacts (black) and foot heights")
for i, leg in enumerate(legs):
    bottom.plot(time, heights[:, i], label=leg)
bottom.set_xlabel("time [s]")
bottom.set_ylabel("foot z in base frame [m]")
bottom.legend(ncol=4, fontsize=8)
fig.tight_layout()
plot = args.out / f"{args.robot}_{args.gait}_contacts.png"
fig.savefig(plot, dpi=110)
print(f"wrote {plot}; duty factor per leg: {np.round(contacts.mean(axis=0), 2)}")

# 4. The GIF.
if frames:
    from PIL import Image

    gif = args.out / f"{args.robot}_{args.gait}.gif"
    images = [Image.fromarray(f) for f in frames]
    images[0].save(gif, save_all=True, append_images=images[1:], duration=round(3000 * env.dt), loop=0)
    print(f"wrote {gif}")
env.close()
