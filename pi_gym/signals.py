"""The proprioceptive signals a PI can show, and how the signals of a robot lay out as one sample vector."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .morphology import Morphology

JOINT_CHANNELS = ("HAA", "HFE", "KFE")
XYZ = ("x", "y", "z")


@dataclass(frozen=True)
class Signal:
    """One proprioceptive signal: per leg (a grid of triplets) or of the trunk (one triplet)."""

    name: str
    per_leg: bool
    per_joint: bool
    unit: str
    description: str

    @property
    def channels(self) -> tuple[str, str, str]:
        """Names of the three channels of one triplet."""
        return JOINT_CHANNELS if self.per_joint else XYZ


SIGNALS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("joint_pos", True, True, "rad", "joint angles, from the encoders"),
        Signal("joint_vel", True, True, "rad/s", "joint angular velocities"),
        Signal(
            "foot_pos", True, False, "m", "foot tip relative to the base origin, base frame (leg kinematics)"
        ),
        Signal(
            "foot_vel", True, False, "m/s", "foot tip velocity relative to the base, base frame (J(q) dq)"
        ),
        Signal("joint_torque", True, True, "N m", "actuator torque at each joint"),
        Signal("foot_force", True, False, "N", "contact force on the foot link from the world, base frame"),
        Signal(
            "foot_force_estimate",
            True,
            False,
            "N",
            "foot_force estimated from joint torques and leg kinematics (quasi-static), base frame",
        ),
        Signal("base_ang_vel", False, False, "rad/s", "base angular velocity, base frame (gyroscope)"),
        Signal(
            "base_lin_acc",
            False,
            False,
            "m/s^2",
            "specific force, base frame (accelerometer: +9.81 up at rest)",
        ),
    )
}
"""Every signal pi-gym knows, by name."""

DEFAULT_SIGNALS = ("joint_pos", "joint_vel", "foot_pos", "foot_vel", "base_ang_vel", "base_lin_acc")
"""The paper's modalities: four leg signals and the two IMU signals."""


DEFAULT_NOISE = {
    "joint_pos": 0.01,
    "joint_vel": 0.2,
    "foot_pos": 0.005,
    "foot_vel": 0.05,
    "joint_torque": 0.5,
    "foot_force": 2.0,
    "foot_force_estimate": 3.0,  # joint_torque's 0.5 N m through stance legs' pinv(J^T): 1.3-3.9 N per axis
    "base_ang_vel": 0.05,
    "base_lin_acc": 0.2,
}
"""Default Gaussian sensor noise (standard deviation, in each signal's unit): the datasets' and the bundled
heads', for ``LocomotionEnv(noise=DEFAULT_NOISE)``."""


def check_signals(signals: Sequence[str]) -> tuple[str, ...]:
    """Validate signal names, keeping their order.

    Raises:
        ValueError: On an unknown or repeated name, listing the valid ones.
    """
    signals = tuple(signals)
    unknown = [s for s in signals if s not in SIGNALS]
    if unknown or not signals or len(set(signals)) != len(signals):
        raise ValueError(f"expected distinct signal names from {list(SIGNALS)}, got {list(signals)}")
    return signals


@dataclass(frozen=True)
class Layout:
    """Where every scalar of every signal sits in a sample vector, for one morphology.

    A signal's block has the shape of its group, ``(rows, cols, 3)`` for a leg signal (cells row by row, the
    three channels of a triplet adjacent) and ``(1, 1, 3)`` for a trunk signal; blocks follow ``signals``.
    ``padded`` marks the scalars with no sensor behind them (a missing joint, an empty grid cell): they hold
    the constant midpoint of their bounds.
    """

    signals: tuple[str, ...]
    morphology: Morphology

    def shape(self, signal: str) -> tuple[int, int, int]:
        """Block shape of a signal."""
        return (*self.morphology.grid, 3) if SIGNALS[signal].per_leg else (1, 1, 3)

    def slices(self) -> dict[str, slice]:
        """Slice of every signal's block in the sample vector."""
        out, start = {}, 0
        for s in self.signals:
            size = int(np.prod(self.shape(s)))
            out[s] = slice(start, start + size)
            start += size
        return out

    @functools.cached_property
    def size(self) -> int:
        """Length of the sample vector."""
        return sum(int(np.prod(self.shape(s))) for s in self.signals)

    def names(self, signal: str) -> tuple[str, ...]:
        """Names of a signal's scalars in sample order, e.g. ``joint_pos/LF/HAA`` or ``base_ang_vel/x``."""
        spec = SIGNALS[signal]
        if not spec.per_leg:
            return tuple(f"{signal}/{c}" for c in spec.channels)
        cells = self.morphology.cell_legs()
        return tuple(
            f"{signal}/{leg.name if leg else f'empty{i}'}/{c}"
            for i, leg in enumerate(cells)
            for c in spec.channels
        )

    @property
    def feature_names(self) -> tuple[str, ...]:
        """Names of every scalar of the sample vector."""
        return tuple(n for s in self.signals for n in self.names(s))

    def padded(self, signal: str) -> NDArray[np.bool_]:
        """Mask of a signal's block: True where no sensor is behind the scalar."""
        mask = np.zeros(self.shape(signal), dtype=bool)
        if not SIGNALS[signal].per_leg:
            return mask
        for i, leg in enumerate(self.morphology.cell_legs()):
            r, c = divmod(i, self.morphology.grid[1])
            if leg is None:
                mask[r, c] = True
            elif SIGNALS[signal].per_joint and leg.joints:
                mask[r, c, len(leg.joints) :] = True
        return mask
