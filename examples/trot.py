"""Walk a robot and look at it: a rendered GIF and a contact timeline, per terrain.

Run ``python examples/trot.py`` (b2 under the convex MPC on uneven ground, then on stairs),
``python examples/trot.py --controller reference --robot go1 --terrain uneven`` or
``python examples/trot.py --robot go2 --gait crawl``. Rendering needs an offscreen OpenGL backend (EGL is
tried by default); without one only the plot is written.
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

from pi_gym.envs import CONTROLLERS, LocomotionEnv, controller_env_kwargs, make_controller

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--controller", default="mpc", choices=list(CONTROLLERS))
parser.add_argument("--robot", default="b2")
parser.add_argument("--gait", default="trot")
parser.add_argument("--terrain", default="uneven,stairs", help="terrains walked in turn")
parser.add_argument("--seconds", type=float, default=4.0, help="per terrain")
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", type=Path, default=Path("runs/examples"), help="output folder")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)
terrains = args.terrain.split(",")
FRAME_EVERY = 6  # control steps per GIF frame

# 1. Per terrain, the environment and the controller: walk forward at 0.6 m/s while turning slightly,
#    keeping the contacts, the feet heights (from the foot-position signal) and a frame every 6 steps.
runs, frames, can_render = [], [], True
for terrain in terrains:
    env = LocomotionEnv(args.robot, terrain=terrain, command=(0.6, 0.0, 0.1), render_mode="rgb_array",
                        **controller_env_kwargs(args.controller))  # fmt: skip
    env.reset(seed=args.seed)
    controller = make_controller(args.controller, env, args.gait)
    feet = env.layout.slices()["foot_pos"]
    contacts, heights = [], []
    if can_render:
        try:
            env.render()
        except Exception as err:  # no OpenGL backend on this machine
            print(f"no rendering ({err}); writing the plot only")
            can_render = False
    for step in range(round(args.seconds / env.dt)):
        obs, reward, terminated, truncated, info = env.step(controller.action())
        contacts.append(info["contact"])
        heights.append(info["clean_proprio"][feet].reshape(4, 3)[:, 2])
        if can_render and step % FRAME_EVERY == 0:
            frames.append(env.render())
        if terminated or truncated:
            print(f"{terrain}: {'fell' if terminated else 'time limit'} after {(step + 1) * env.dt:.1f} s")
            break
    runs.append((terrain, np.array(contacts), np.array(heights)))
    env.close()

# 2. The contact timelines (black: foot on the ground) and the feet heights below the base.
legs = [leg.name for leg in env.layout.morphology.legs]
fig, axes = plt.subplots(2 * len(runs), 1, figsize=(8, 3.2 * len(runs)), squeeze=False)
for (terrain, contacts, heights), top, bottom in zip(runs, axes[::2, 0], axes[1::2, 0], strict=True):
    time = np.arange(len(contacts)) * env.dt
    top.imshow(contacts.T, aspect="auto", cmap="Greys", interpolation="nearest",
               extent=(0, time[-1] + env.dt, len(legs) - 0.5, -0.5))  # fmt: skip
    top.set_yticks(range(len(legs)), legs)
    top.set_title(f"{args.robot} {args.gait} ({args.controller}), {terrain}: contacts (black), foot heights")
    for i, leg in enumerate(legs):
        bottom.plot(time, heights[:, i], label=leg)
    bottom.set_xlim(0, time[-1] + env.dt)
    bottom.set_ylabel("foot z, base [m]")
    bottom.legend(ncol=4, fontsize=8)
axes[-1, 0].set_xlabel("time [s]")
fig.tight_layout()
name = f"{args.robot}_{args.gait}_{args.controller}"
plot = args.out / f"{name}_contacts.png"
fig.savefig(plot, dpi=100)
print(f"wrote {plot}; duty factor per leg: {[np.round(c.mean(axis=0), 2).tolist() for _, c, _ in runs]}")

# 3. The GIF.
if frames:
    from PIL import Image

    gif = args.out / f"{name}.gif"
    images = [Image.fromarray(f) for f in frames]
    duration = round(1000 * FRAME_EVERY * env.dt)  # real time
    images[0].save(gif, save_all=True, append_images=images[1:], duration=duration, loop=0)
    print(f"wrote {gif}")
