"""A periodic gait generator: each leg's phase, its contact now and the contact schedule over a horizon."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..gaits import Gait


class PeriodicGait:
    """The phase clock of a gait: a leg is in stance while its phase is below the duty factor.

    Args:
        gait: Timing of the gait (duty factor, per-leg phase offsets).
        frequency: Cycles per second.

    Example:
        >>> from pi_gym.envs.gaits import get_gait
        >>> clock = PeriodicGait(get_gait("trot"), frequency=2.0)
        >>> clock.schedule(4, 0.125).astype(int).tolist()
        [[1, 0, 0, 1], [1, 0, 0, 1], [0, 1, 1, 0], [0, 1, 1, 0]]
    """

    def __init__(self, gait: Gait, frequency: float) -> None:
        self.gait, self.frequency = gait, float(frequency)
        self.offsets = np.asarray(gait.offsets)
        self.phase = 0.0

    def reset(self) -> None:
        """Restart the clock at phase 0."""
        self.phase = 0.0

    def advance(self, dt: float) -> None:
        """Move the clock on by ``dt`` seconds."""
        self.phase = (self.phase + dt * self.frequency) % 1.0

    @property
    def stance_time(self) -> float:
        """Seconds a foot stays on the ground per cycle."""
        return self.gait.duty / self.frequency

    @property
    def swing_time(self) -> float:
        """Seconds a foot flies per cycle."""
        return (1.0 - self.gait.duty) / self.frequency

    def leg_phases(self, ahead: float | NDArray[np.float64] = 0.0) -> NDArray[np.float64]:
        """Each leg's phase in [0, 1), ``ahead`` seconds from now (shape ``(..., 4)``)."""
        ahead = np.asarray(ahead, dtype=np.float64)[..., None]
        return (self.phase + ahead * self.frequency + self.offsets) % 1.0

    def contact(self) -> NDArray[np.bool_]:
        """Which legs are in stance now."""
        return self.leg_phases() < self.gait.duty

    def swing_progress(self) -> NDArray[np.float64]:
        """How far through its swing each leg is, in [0, 1) (0 for legs in stance)."""
        phase = self.leg_phases()
        return np.where(phase < self.gait.duty, 0.0, (phase - self.gait.duty) / (1.0 - self.gait.duty))

    def time_to_touchdown(self) -> NDArray[np.float64]:
        """Seconds until each leg next lands (0 for legs in stance)."""
        phase = self.leg_phases()
        return np.where(phase < self.gait.duty, 0.0, (1.0 - phase) / self.frequency)

    def schedule(self, steps: int, dt: float) -> NDArray[np.bool_]:
        """Contact of each leg ``(steps, 4)`` at the middles of ``steps`` intervals of ``dt`` seconds."""
        return self.leg_phases((np.arange(steps) + 0.5) * dt) < self.gait.duty
