"""The locomotion controllers by name and the env arguments each needs, for data collection and benchmarks."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from .gaits import GaitController
from .mpc import MPCController

CONTROLLERS: dict[str, type[GaitController] | type[MPCController]] = {
    "mpc": MPCController,
    "reference": GaitController,
}
"""Controllers by name: ``mpc`` (convex MPC, motor commands at 50 Hz), ``reference`` (the kinematic gait)."""


def get_controller(name: str) -> type[GaitController] | type[MPCController]:
    """The controller class of that name; an unknown name lists the valid ones."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose from {list(CONTROLLERS)}")
    return CONTROLLERS[name]


def controller_env_kwargs(name: str) -> dict[str, Any]:
    """The env arguments the controller of that name needs (``gym.make(env_id, **these)``)."""
    return dict(get_controller(name).env_kwargs)


def make_controller(
    name: str, env: gym.Env, gait: str = "trot", **kwargs: Any
) -> GaitController | MPCController:
    """The controller ``name`` for ``env`` (made with :func:`controller_env_kwargs`) walking ``gait``.

    Example:
        >>> from pi_gym.envs import LocomotionEnv
        >>> env = LocomotionEnv("go2", **controller_env_kwargs("mpc"))
        >>> obs, info = env.reset(seed=0)
        >>> type(make_controller("mpc", env, "crawl")).__name__
        'MPCController'
    """
    return get_controller(name)(env.unwrapped, gait, **kwargs)
