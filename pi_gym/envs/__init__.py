"""pi-gym's MuJoCo quadruped locomotion environments, terrains and reference gaits."""

from __future__ import annotations

from .locomotion import COMMAND_RANGE, REWARD_WEIGHTS, LocomotionEnv
from .robots import ROBOTS, get_robot
from .terrain import TERRAINS

__all__ = ["COMMAND_RANGE", "REWARD_WEIGHTS", "ROBOTS", "TERRAINS", "LocomotionEnv", "get_robot"]
