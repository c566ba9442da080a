"""The friction a blind robot can infer from its own feet: the force ratio at which a stance foot slides."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class FrictionEstimate:
    """The friction coefficient to plan with, lowered when a stance foot slides and measured as it does.

    A foot that slides under Coulomb friction pushes with a tangential force of ``mu_ground`` times its
    normal force, so its foot-force sensor measures the ground's friction while it slides. A foot counts as
    sliding when its sole has moved faster than ``slip_speed`` for ``slip_steps`` control steps in a row: a
    touchdown's impact moves the sole for a step or two without the foot sliding (its force ratio then says
    nothing about the ground). Each sliding foot's ratio, times ``margin``, caps the estimate (by default
    half of it: the legs' forces stray from the plan's, so a plan at the cone's edge slides more often;
    docs/environments.md has the measurements); without a slide it recovers towards ``nominal`` at
    ``recovery`` per second. On ground at least as grippy as
    ``nominal`` the estimate stays there: a foot that slides there slides at the ground's higher ratio.

    Args:
        nominal: The friction coefficient assumed until a foot slides (and the estimate's ceiling).
        floor: The estimate's lower bound.
        slip_speed: Sole speed (m/s) above which a stance foot moves.
        slip_steps: Control steps in a row a sole must move to count as sliding.
        margin: The fraction of a sliding foot's force ratio the estimate takes (the plan stays inside
            the measured cone).
        recovery: How fast the estimate rises back towards ``nominal`` (per second).

    Attributes:
        mu: The estimate.

    Example:
        >>> estimate = FrictionEstimate(nominal=0.5)
        >>> stance, moving = np.ones(4, bool), np.array([0.3, 0.0, 0.0, 0.0])  # LF slides at 0.3 m/s
        >>> forces = np.array([[30.0, 0.0, 100.0]] * 4)  # pushing forward at 0.3 of the normal force
        >>> for _ in range(3):
        ...     mu = estimate.update(stance, moving, forces, dt=0.02)
        >>> round(mu, 2)
        0.15
    """

    def __init__(
        self,
        nominal: float,
        floor: float = 0.1,
        slip_speed: float = 0.1,
        slip_steps: int = 3,
        margin: float = 0.5,
        recovery: float = 0.05,
    ) -> None:
        if not 0 < floor <= nominal:
            raise ValueError(
                f"friction estimate needs 0 < floor <= nominal, got floor={floor}, nominal={nominal}"
            )
        self.nominal, self.floor, self.slip_speed = float(nominal), float(floor), float(slip_speed)
        self.slip_steps, self.margin, self.recovery = int(slip_steps), float(margin), float(recovery)
        self.reset()

    def reset(self) -> None:
        """Back to ``nominal``, no foot moving."""
        self.mu = self.nominal
        self._moving = np.zeros(4, dtype=np.int64)

    def update(
        self,
        stance: NDArray[np.bool_],
        sole_speed: NDArray[np.float64],
        forces: NDArray[np.float64],
        dt: float,
    ) -> float:
        """The estimate after one control step of ``dt`` s.

        Args:
            stance: Which feet stand (the controller's stance that the contact sensors confirm) ``(4,)``.
            sole_speed: Each sole's horizontal speed (m/s) ``(4,)``.
            forces: Each foot's measured ground reaction force, world frame ``(4, 3)`` (N).
            dt: Seconds since the last update.
        """
        self._moving = np.where(stance & (sole_speed > self.slip_speed), self._moving + 1, 0)
        sliding = (self._moving >= self.slip_steps) & (forces[:, 2] > 0)
        if sliding.any():
            ratio = np.hypot(forces[sliding, 0], forces[sliding, 1]) / forces[sliding, 2]
            self.mu = float(np.clip(self.margin * ratio.min(), self.floor, self.mu))
        else:
            self.mu = min(self.nominal, self.mu + self.recovery * dt)
        return self.mu
