"""Encode a synthetic trotting quadruped's joint signals into Proprioceptive Images and save them as PNGs.

    python examples/encode_signals.py                    # writes runs/examples/pi_trot.png, pi_components.png
    python examples/encode_signals.py --out docs/images  # the pictures of the docs

Each PI is an RGB image: the red, green and blue channels hold the HAA, HFE and KFE joints of a leg, and
the four legs sit where they are on the robot (LF RF on top, LH RH below).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pi_gym.encoding import PIEncoder, SignalGroup
from pi_gym.synthetic import JOINT_POS_BOUNDS, JOINT_VEL_BOUNDS, LEGS, trotting_joints

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("runs/examples"), help="output folder")
parser.add_argument("--window", type=int, default=10, help="samples in a PI's window, 3 to 20")
args = parser.parse_args()
if not 3 <= args.window <= 20:  # the second figure shows the window that ends at step 32
    parser.error(f"--window takes 3 to 20 samples, got {args.window}")
args.out.mkdir(parents=True, exist_ok=True)

# 1. Signals: one second of trotting at 100 Hz, (time, leg, joint), with a little sensor noise.
dt = 0.01
q, qd = trotting_joints(steps=100, dt=dt, noise=0.005)

# 2. The encoder: two leg signals, each a 2 x 2 grid of (HAA, HFE, KFE) triplets with global bounds.
leg_names = [f"{leg}/{joint}" for leg in LEGS for joint in ("HAA", "HFE", "KFE")]
encoder = PIEncoder(
    [
        SignalGroup(
            "joint_pos", *JOINT_POS_BOUNDS, grid=(2, 2), channel_names=tuple(f"q/{n}" for n in leg_names)
        ),
        SignalGroup(
            "joint_vel", *JOINT_VEL_BOUNDS, grid=(2, 2), channel_names=tuple(f"qd/{n}" for n in leg_names)
        ),
    ],
    window=args.window,
)


# 3. Stream: reset with the first sample, then push one sample per step, as an environment wrapper does.
def sample(t: int) -> np.ndarray:
    return np.concatenate([q[t].ravel(), qd[t].ravel()])[None]  # (num_envs=1, 24)


frames = [encoder.reset(sample(0))]
frames += [encoder.push(sample(t)) for t in range(1, len(q))]


def rgb(image: np.ndarray) -> np.ndarray:
    """Channel-first uint8 (3, H, W) -> (H, W, 3) for display."""
    return np.transpose(image, (1, 2, 0))


# 4. Figure 1: the two signals at four moments of a gait cycle (a cycle is 0.5 s = 50 steps).
steps = [20, 32, 45, 57]
fig, axes = plt.subplots(2, len(steps), figsize=(2.6 * len(steps), 6.0))
for col, t in enumerate(steps):
    for row, name in enumerate(("joint_pos", "joint_vel")):
        ax = axes[row, col]
        ax.imshow(rgb(frames[t][name][0]), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{name}, t = {t * dt:.2f} s", fontsize=9)
fig.suptitle("Proprioceptive Images of a trotting quadruped (legs LF RF / LH RH; R, G, B = HAA, HFE, KFE)",
             fontsize=10)  # fmt: skip
fig.tight_layout()
fig.savefig(args.out / "pi_trot.png", dpi=110)

# 5. Figure 2: the four quadrants of one leg's PI (LF joint positions), channel by channel.
w = args.window
tile = frames[steps[1]]["joint_pos"][0][:, : 2 * w, : 2 * w]  # LF is the top-left tile
quadrants = {"slope dynamics": tile[:, :w, :w], "spike pattern": tile[:, :w, w:],
             "polar distance": tile[:, w:, :w], "cymatic (local shift)": tile[:, w:, w:]}  # fmt: skip
fig, axes = plt.subplots(3, 5, figsize=(11, 6.8))
for k, joint in enumerate(("HAA", "HFE", "KFE")):
    axes[k, 0].plot(np.arange(-w + 1, 1) * dt, q[steps[1] - w + 1 : steps[1] + 1, 0, k], "o-", ms=3)
    axes[k, 0].set_ylabel(f"LF {joint} [rad]", fontsize=9)
    axes[k, 0].tick_params(labelsize=7)
    for col, (title, image) in enumerate(quadrants.items(), start=1):
        ax = axes[k, col]
        ax.imshow(image[k], cmap="gray", vmin=0, vmax=255, interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        if k == 0:
            ax.set_title(title, fontsize=9)
axes[0, 0].set_title(f"window (last {w} samples)", fontsize=9)
axes[2, 0].set_xlabel("time [s]", fontsize=9)
fig.suptitle("The four sub-images of one triplet PI (left front leg, joint positions)", fontsize=10)
fig.tight_layout()
fig.savefig(args.out / "pi_components.png", dpi=110)

print(f"wrote {args.out / 'pi_trot.png'} and {args.out / 'pi_components.png'}")
