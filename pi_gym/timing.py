"""The control period: seconds per env step and per dataset sample, where nothing else sets one.

One constant, at the bottom of the package (this module imports nothing), so that the envs, the dataset
collection and the contact heads read the same default without importing each other.

Example:
    >>> from pi_gym.timing import DEFAULT_CONTROL_DT
    >>> round(1 / DEFAULT_CONTROL_DT)  # Hz
    50
"""

from __future__ import annotations

DEFAULT_CONTROL_DT = 0.02
"""Seconds per step (50 Hz): the default ``control_dt`` of :class:`~pi_gym.envs.LocomotionEnv`, the sample
period of a collection whose controller sets no rate of its own, and the rate of a contact head's card that
records none (every dataset was collected at it before cards recorded their rate)."""
