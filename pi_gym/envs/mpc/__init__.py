"""Convex model-predictive locomotion: gait clock, footholds, swings, ground, friction, the force QP."""

from __future__ import annotations

from .centroidal import CentroidalMPC, rigid_body
from .controller import MPCController
from .friction import FrictionEstimate
from .gait import PeriodicGait
from .ground import GroundPlane
from .solvers import SOLVERS, get_solver
from .swing import FootholdPlanner, SwingTrajectory

__all__ = [
    "SOLVERS",
    "CentroidalMPC",
    "FootholdPlanner",
    "FrictionEstimate",
    "GroundPlane",
    "MPCController",
    "PeriodicGait",
    "SwingTrajectory",
    "get_solver",
    "rigid_body",
]
