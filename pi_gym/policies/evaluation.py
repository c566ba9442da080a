"""Evaluation on a fixed set of seeded episodes: the same episodes for every policy, mode and seed.

Episode ``i`` of a set starts from ``env.reset(seed=first_seed + i)``: its terrain, friction, command and
dynamics (whatever the env draws at reset) are a function of that seed alone. One ``VecEnv`` of ``n``
sub-environments runs episodes ``0 .. n-1`` side by side (SB3's ``VecEnv.seed(s)`` seeds sub-env ``i`` with
``s + i``), so a policy acts on the whole batch at once; an env made again, after a resume or in another
process, replays the same episodes. A policy is an SB3 agent (deterministic actions; recurrent agents keep
their state per episode) or ``None``, which sends zero actions: with position actions a robot holding its
standing pose, with residual actions the reference gait alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

EVAL_SEED = 1_000_000
"""Seed of the first evaluation episode: far from the training seeds (0, 1, ...) and their sub-envs."""

METRICS = ("return", "length", "fell", "tracking_error", "yaw_error")
"""Per-episode outcomes: return (the env's reward, not normalized), length (steps), fell (terminated before
the time limit), tracking error (mean over steps of ``|v_xy - command_xy|``, m/s, base frame) and yaw-rate
error (mean ``|w_z - command_yaw|``, rad/s), the last two for envs whose ``info`` has a ``command`` and the
base's true velocity (pi-gym's locomotion envs)."""


def run_episodes(
    env: VecEnv, policy: BaseAlgorithm | None, first_seed: int = EVAL_SEED
) -> list[dict[str, Any]]:
    """One episode in each sub-environment of ``env``, sub-env ``i`` from seed ``first_seed + i``.

    Returns one record per episode, in seed order: ``seed`` and the :data:`METRICS` (tracking errors
    ``None`` where the env reports no command).

    Example:
        >>> from stable_baselines3.common.env_util import make_vec_env
        >>> env = make_vec_env("Ant-v5", 2, env_kwargs={"max_episode_steps": 5})
        >>> [(e["seed"], e["length"]) for e in run_episodes(env, None)]
        [(1000000, 5), (1000001, 5)]
    """
    n = env.num_envs
    env.seed(first_seed)
    obs = env.reset()
    state, starts = None, np.ones(n, dtype=bool)
    returns, lengths = np.zeros(n), np.zeros(n, dtype=int)
    errors: list[list[float]] = [[] for _ in range(n)]
    yaw: list[list[float]] = [[] for _ in range(n)]
    episodes: list[dict[str, Any] | None] = [None] * n
    zeros = np.zeros((n, *env.action_space.shape), dtype=env.action_space.dtype)
    while any(e is None for e in episodes):
        if policy is None:
            actions = zeros
        else:
            actions, state = policy.predict(obs, state=state, episode_start=starts, deterministic=True)
        obs, rewards, dones, infos = env.step(actions)
        starts = dones
        for i, info in enumerate(infos):
            if episodes[i] is not None:
                continue
            returns[i] += rewards[i]
            lengths[i] += 1
            if "base_lin_vel" in info and "command" in info:
                command, v = info["command"], info["base_lin_vel"]
                errors[i].append(float(np.hypot(*(v[:2] - command[:2]))))
                yaw[i].append(abs(float(info["base_ang_vel"][2] - command[2])))
            if dones[i]:
                episodes[i] = {
                    "seed": first_seed + i, "return": float(returns[i]), "length": int(lengths[i]),
                    "fell": not info.get("TimeLimit.truncated", False),
                    "tracking_error": float(np.mean(errors[i])) if errors[i] else None,
                    "yaw_error": float(np.mean(yaw[i])) if yaw[i] else None,
                }  # fmt: skip
    return [e for e in episodes if e is not None]


def summary(episodes: list[dict[str, Any]]) -> dict[str, float | None]:
    """Means of the :data:`METRICS` over episodes (``fell``: the fall rate), and their count.

    Example:
        >>> summary([{"return": 1.0, "length": 3, "fell": True, "tracking_error": None, "yaw_error": None},
        ...          {"return": 3.0, "length": 5, "fell": False, "tracking_error": None, "yaw_error": None}])
        {'return': 2.0, 'length': 4.0, 'fell': 0.5, 'tracking_error': None, 'yaw_error': None, 'episodes': 2}
    """
    out: dict[str, float | None] = {}
    for metric in METRICS:
        values = [e[metric] for e in episodes if e[metric] is not None]
        out[metric] = float(np.mean(values)) if values else None
    out["episodes"] = len(episodes)
    return out
