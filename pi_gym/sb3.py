"""Stable-Baselines3 support: :mod:`pi_gym.wrappers.sb3` (``PIVecEnv``, ``make_sb3_vec_env``), re-exported."""

from __future__ import annotations

from .wrappers.sb3 import *  # noqa: F403
from .wrappers.sb3 import __all__  # noqa: F401
