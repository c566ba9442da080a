"""Wrap an existing legged Gymnasium environment so that its observations are Proprioceptive Images.

Run ``python examples/wrap_env.py`` (Ant-v5) or ``python examples/wrap_env.py --env
pi_gym/GymQuadruped-go1-v0``; it prints what the wrapper found and writes a picture of the rollout and the
bounds it used into ``--out`` (``runs/examples``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import pi_gym
from pi_gym.viz import save_rollout

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--env", default="Ant-v5")
parser.add_argument("--steps", type=int, default=50)
parser.add_argument("--out", type=Path, default=Path("runs/examples"), help="output folder")
args = parser.parse_args()

# 1. Wrap: the legs, the signals and their bounds are found from the MuJoCo model.
env = pi_gym.PIObservation(gym.make(args.env), window=10, include_proprio=True)
print("legs:", [(leg.name, leg.cell, leg.joints) for leg in env.layout.morphology.legs])
print("bounds from:", env.bounds.sources)
print("observation space:", {k: v.shape for k, v in env.observation_space.spaces.items()})

# 2. Run it like any Gymnasium env; keep the observations to look at them.
obs, info = env.reset(seed=0)
env.action_space.seed(0)
observations = [obs]
for _ in range(args.steps - 1):
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    observations.append(obs)
    if terminated or truncated:
        break
accelerometer = obs["proprio"][env.layout.slices()["base_lin_acc"]]
print(f"last accelerometer reading (base frame, m/s^2): {np.round(accelerometer, 2)}")

# 3. Save the bounds (they define the images) and a picture of the rollout.
picture = save_rollout(observations, env.layout, args.out / "wrapped_env.png")
env.bounds.save(args.out / "bounds.json")
print(f"wrote {picture} and {args.out / 'bounds.json'}")
