"""Train PPO on Proprioceptive Images with Stable-Baselines3, then score the agent.

Run ``python examples/train_ppo_pi.py`` (Ant-v5, 16k steps: about a minute on one CPU core, enough to see the
pieces work, far from enough to walk well) or ``--env pi_gym/B2-v0 --contact`` to add the bundled B2 contact
head's per-foot probabilities to the observation. The agent is saved to ``runs/examples/ppo_pi.zip`` unless
``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy

from pi_gym.policies import PIPolicy
from pi_gym.policies.train import TrainingProgress
from pi_gym.sb3 import make_sb3_vec_env

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--env", default="Ant-v5")
parser.add_argument("--timesteps", type=int, default=16_384)
parser.add_argument("--n-steps", type=int, default=512, help="PPO rollout length per env")
parser.add_argument("--contact", action="store_true", help="add the b2 contact head (B2 envs only)")
parser.add_argument("--eval-episodes", type=int, default=4)
parser.add_argument("--out", type=Path, default=Path("runs/examples/ppo_pi.zip"), help="the saved agent")
args = parser.parse_args()

# 1. Four sub-environments whose proprioception is encoded as PIs in one batched call per step
#    (and, with --contact, classified by the pretrained head in one batched call).
venv = make_sb3_vec_env(args.env, n_envs=4, contact_head="b2" if args.contact else None)
print({key: space.shape for key, space in venv.observation_space.spaces.items()})

# 2. PPO with PIPolicy: one shared patch embedding of every 20 x 20 PI tile (NatureCNN needs >= 36 x 36),
#    the tiles fused, then SB3's actor and critic heads. The progress bar also moves during the updates.
model = PPO(PIPolicy, venv, n_steps=args.n_steps, batch_size=128, seed=0)
model.learn(args.timesteps, callback=TrainingProgress())
model.save(args.out)

# 3. The deterministic policy's return over a few episodes.
mean, std = evaluate_policy(model, venv, n_eval_episodes=args.eval_episodes)
print(f"mean return {mean:.1f} +- {std:.1f}; saved {args.out}")
