"""Synthetic proprioception of a trotting quadruped, for demonstrations and benchmarks of the encoder.

No simulator is involved: the joints follow a phase-based trot (diagonal legs in phase, the two pairs half
a cycle apart), with the knee flexing during swing, and optional Gaussian sensor noise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

LEGS = ("LF", "RF", "LH", "RH")
"""Leg order of the synthetic signals: the grid ``[[LF, RF], [LH, RH]]`` read row by row."""

JOINT_POS_BOUNDS = (np.array([-0.8, -1.0, -2.7]), np.array([0.8, 3.5, -0.8]))
"""Global bounds of (HAA, HFE, KFE) joint positions in rad, those of a Unitree Go1's joint ranges."""

JOINT_VEL_BOUNDS = (np.full(3, -20.0), np.full(3, 20.0))
"""Global bounds of joint velocities in rad/s."""


def trotting_joints(
    steps: int, dt: float = 0.01, frequency: float = 2.0, noise: float = 0.0, seed: int | None = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint positions and velocities of a trotting quadruped.

    Args:
        steps: Number of time steps.
        dt: Sampling period in seconds.
        frequency: Gait frequency in Hz.
        noise: Standard deviation of Gaussian noise added to positions (rad) and, times 10, to velocities.
        seed: Seed of the noise.

    Returns:
        ``(positions, velocities)``, each of shape ``(steps, 4, 3)``: time, leg (:data:`LEGS`), joint
        (HAA, HFE, KFE).

    Example:
        >>> q, qd = trotting_joints(50)
        >>> q.shape, qd.shape
        ((50, 4, 3), (50, 4, 3))
    """
    t = np.arange(steps)[:, None] * dt
    offset = np.array([0.0, 0.5, 0.5, 0.0])  # LF and RH together, RF and LH half a cycle later
    phase = 2 * np.pi * (frequency * t + offset)  # (steps, 4)
    omega = 2 * np.pi * frequency
    swing = np.maximum(np.sin(phase), 0.0)
    side = np.array([1.0, -1.0, 1.0, -1.0])
    positions = np.stack(
        [side * 0.05 * np.sin(phase), 0.8 + 0.3 * np.cos(phase), -1.5 - 0.5 * swing], axis=-1
    )
    velocities = np.stack(
        [side * 0.05 * omega * np.cos(phase), -0.3 * omega * np.sin(phase),
         -0.5 * omega * np.cos(phase) * (np.sin(phase) > 0)],
        axis=-1,
    )  # fmt: skip
    if noise > 0:
        rng = np.random.default_rng(seed)
        positions = positions + rng.normal(0.0, noise, positions.shape)
        velocities = velocities + rng.normal(0.0, 10 * noise, velocities.shape)
    return positions, velocities
