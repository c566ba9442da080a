"""The ground under a blind robot: a plane through the points its feet last stood on."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class GroundPlane:
    """A least-squares plane through each foot's last stance point, its slope low-pass filtered.

    The plane passes through the centroid of the four points with the filtered slope (so a step under one foot
    tilts it gradually, not at the instant of touchdown). It gives the height of the ground anywhere and the
    roll and pitch of a body that stands parallel to it (MIT Cheetah, Quadruped-PyMPC).

    Args:
        time_constant: Seconds of the slope's first-order low-pass filter.

    Example:
        >>> plane = GroundPlane(time_constant=0.1)
        >>> feet = np.array([[0.3, 0.2, 0.09], [0.3, -0.2, 0.06], [-0.3, 0.2, 0.03], [-0.3, -0.2, 0.0]])
        >>> plane.reset(feet)  # rising 10 cm per metre forward, 7.5 cm per metre to the left
        >>> round(float(plane.height(np.zeros(2))), 3), np.round(plane.attitude(0.0), 3).tolist()
        (0.045, [0.075, -0.1])
    """

    def __init__(self, time_constant: float) -> None:
        self.time_constant = float(time_constant)
        self.points = np.zeros((4, 3))
        self.slope = np.zeros(2)
        self.centre = np.zeros(3)

    def fit(self) -> NDArray[np.float64]:
        """The slope ``(dz/dx, dz/dy)`` of the least-squares plane through :attr:`points` (sets the centre).

        The normal equations about the centroid, a 2 x 2 system solved in closed form (this runs at every
        control step; ``np.linalg.lstsq`` cost more than the rest of the ground's work).
        """
        self.centre = self.points.mean(axis=0)
        d = self.points - self.centre
        xx, xy, yy = d[:, 0] @ d[:, 0], d[:, 0] @ d[:, 1], d[:, 1] @ d[:, 1]
        xz, yz = d[:, 0] @ d[:, 2], d[:, 1] @ d[:, 2]
        det = xx * yy - xy * xy
        if det <= 1e-12 * max(xx + yy, 1e-12) ** 2:  # the points on a line: keep the slope
            return self.slope
        return np.array([yy * xz - xy * yz, xx * yz - xy * xz]) / det

    def reset(self, points: NDArray[np.float64]) -> None:
        """Start from the feet where they stand now ``(4, 3)``, unfiltered."""
        self.points = np.array(points, dtype=np.float64)
        self.slope = self.fit()

    def update(self, points: NDArray[np.float64], stance: NDArray[np.bool_], dt: float) -> None:
        """Take the stance feet's points ``(4, 3)`` as their latest, refit, filter the slope over ``dt`` s."""
        self.points[stance] = points[stance]
        self.slope = self.slope + (self.fit() - self.slope) * dt / (self.time_constant + dt)

    def height(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Ground heights at points ``(..., 2)``."""
        return self.centre[2] + (np.asarray(xy) - self.centre[:2]) @ self.slope

    def attitude(self, yaw: float) -> NDArray[np.float64]:
        """Roll and pitch (rad) of a body with heading ``yaw`` standing parallel to the plane."""
        c, s = np.cos(yaw), np.sin(yaw)
        forward, left = self.slope @ [c, s], self.slope @ [-s, c]
        return np.array([np.arctan(left), -np.arctan(forward)])
