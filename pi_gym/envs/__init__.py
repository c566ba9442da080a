"""pi-gym's MuJoCo quadruped locomotion environments, terrains, reference gaits and convex-MPC controller."""

from __future__ import annotations

from .controllers import CONTROLLERS, controller_env_kwargs, get_controller, make_controller
from .gaits import GAITS, GaitController
from .locomotion import (
    ACTION_TYPES,
    COMMAND_RANGE,
    DYNAMICS,
    MAX_PAYLOAD_FRACTION,
    MOTOR_FIELDS,
    REWARD_WEIGHTS,
    LocomotionEnv,
)
from .mpc import MPCController
from .robots import ROBOTS, get_robot
from .terrain import TERRAINS

__all__ = [
    "ACTION_TYPES",
    "COMMAND_RANGE",
    "CONTROLLERS",
    "DYNAMICS",
    "GAITS",
    "MAX_PAYLOAD_FRACTION",
    "MOTOR_FIELDS",
    "REWARD_WEIGHTS",
    "ROBOTS",
    "TERRAINS",
    "GaitController",
    "LocomotionEnv",
    "MPCController",
    "controller_env_kwargs",
    "get_controller",
    "get_robot",
    "make_controller",
]
