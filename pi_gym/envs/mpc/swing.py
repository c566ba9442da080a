"""Footholds (Raibert heuristic with a capture-point correction) and smooth swing-foot trajectories."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

GRAVITY = 9.81


def smoothstep(s: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
    """The cubic Bezier ``3 s^2 - 2 s^3`` from 0 to 1 with zero end slopes, and its first two derivatives."""
    return s * s * (3 - 2 * s), 6 * s * (1 - s), 6 - 12 * s


class FootholdPlanner:
    """Where each foot lands: under its hip at mid-stance, corrected by the capture point.

    ``p = hip(t_touchdown) + v T_stance / 2 + sqrt(h / g) (v - v_cmd)``, world frame, the correction clipped
    to ``max_correction``.

    Args:
        height: Height of the centre of mass above the feet (m), for the capture-point gain ``sqrt(h / g)``.
        max_correction: Largest capture-point correction (m).

    Example:
        >>> planner = FootholdPlanner(height=0.3, max_correction=0.1)
        >>> v = np.array([0.5, 0.0])
        >>> planner.plan(np.zeros((4, 2)), v, v, 0.0, 0.2, np.zeros(4))[0].tolist()
        [0.05, 0.0]
    """

    def __init__(self, height: float, max_correction: float) -> None:
        self.gain = float(np.sqrt(height / GRAVITY))
        self.max_correction = float(max_correction)

    def plan(
        self,
        hips: NDArray[np.float64],
        velocity: NDArray[np.float64],
        command: NDArray[np.float64],
        yaw_rate: float,
        stance_time: float,
        time_to_touchdown: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Touchdown points ``(4, 2)`` in the world.

        Args:
            hips: Each leg's nominal foot point under its hip now, world x y ``(4, 2)``.
            velocity: The base's horizontal velocity, world ``(2,)``.
            command: The commanded horizontal velocity, world ``(2,)``.
            yaw_rate: The commanded yaw rate (rad/s).
            stance_time: Seconds of a stance.
            time_to_touchdown: Seconds until each leg lands ``(4,)``.
        """
        centre = hips.mean(axis=0)
        arm = hips - centre
        turn = np.stack([-arm[:, 1], arm[:, 0]], axis=1) * yaw_rate  # velocity of a hip point under the yaw
        ahead = time_to_touchdown[:, None]
        hips_then = hips + (command + turn) * ahead
        correction = np.clip(self.gain * (velocity - command), -self.max_correction, self.max_correction)
        return hips_then + (command + turn) * stance_time / 2 + correction


class SwingTrajectory:
    """A foot's flight from lift-off to touchdown: cubic Bezier in x y, up to an apex and down in z.

    The foot lifts and lands vertically: it moves in x y only within the ``travel`` part of the swing, so it
    does not drag along the ground as it lifts nor as it lands.

    Args:
        height: Apex height above the higher of the lift-off and touchdown points (m).
        travel: The fractions of the swing at which the x y motion starts and ends.

    Example:
        >>> swing = SwingTrajectory(height=0.1)
        >>> p, v, a = swing.at(np.zeros(3), np.array([0.2, 0.0, 0.0]), 0.5, 0.3)
        >>> np.round(p, 3).tolist()
        [0.1, 0.0, 0.1]
    """

    def __init__(self, height: float, travel: tuple[float, float] = (0.1, 0.9)) -> None:
        self.height = float(height)
        self.travel = travel

    def at(
        self, start: NDArray[np.float64], end: NDArray[np.float64], s: float, duration: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Position, velocity and acceleration at progress ``s`` in [0, 1] of a swing of ``duration`` s."""
        lo, hi = self.travel
        u = min(max((s - lo) / (hi - lo), 0.0), 1.0)  # x y move only once the foot is off the ground
        b, db, ddb = smoothstep(np.float64(u))
        rate = 1.0 / ((hi - lo) * duration) if lo < s < hi else 0.0
        p = start + b * (end - start)
        v = db * rate * (end - start)
        a = ddb * rate**2 * (end - start)
        apex = max(start[2], end[2]) + self.height
        lo, hi, half = (start[2], apex, 2 * s) if s < 0.5 else (apex, end[2], 2 * s - 1)  # up, then down
        bz, dbz, ddbz = smoothstep(np.float64(half))
        p[2] = lo + bz * (hi - lo)
        v[2] = (hi - lo) * dbz * 2 / duration
        a[2] = (hi - lo) * ddbz * 4 / duration**2
        return p, v, a
