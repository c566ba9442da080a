"""The non-learned baseline: a threshold on each foot's vertical ground-reaction force.

The threshold is swept on the training split (the value with the best leg-average accuracy wins) and applied
to every foot. By default it reads the ``foot_force`` signal, the simulator's contact force with the
dataset's sensor noise: an oracle, as the labels come from the same contacts, so an optimistic reference for
robots with foot force sensors. With ``signal="foot_force_estimate"`` it reads the force estimated from the
joint torques and leg kinematics, which a robot without foot sensors can compute.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..datasets import contact_state, state_contacts
from .inputs import FORCE_SIGNALS, ModelInput


class GRFThreshold:
    """Contact where the vertical foot force exceeds one threshold, swept on training data.

    Its inputs are :func:`~pi_gym.contact.inputs.vertical_forces` of its ``signal``, which its ``input_kind``
    names (the class's is the oracle's, ``FOOT_FORCE``).

    Args:
        threshold: The force above which a foot is in contact, newtons (``None``: fit it).
        signal: ``foot_force`` (the simulator's contact force, an oracle) or ``foot_force_estimate`` (the
            force estimated from the joint torques).

    Raises:
        ValueError: If ``signal`` is neither.

    Example:
        >>> f = np.array([[0.0, 50, 3, 80]]); s = GRFThreshold().fit(f, [5]).threshold
        >>> GRFThreshold(threshold=s).predict(np.array([[1.0, 60, 2, 90]])).tolist()
        [5]
        >>> GRFThreshold(signal="foot_force_estimate").input_kind
        <ModelInput.FOOT_FORCE_ESTIMATE: 'foot_force_estimate'>
    """

    kind = "grf_threshold"
    input_kind = ModelInput.FOOT_FORCE

    def __init__(self, threshold: float | None = None, signal: str = "foot_force") -> None:
        if signal not in FORCE_SIGNALS:
            raise ValueError(f"signal must be one of {list(FORCE_SIGNALS)}, got {signal!r}")
        self.threshold = threshold
        self.input_kind = ModelInput(signal)

    def fit(
        self, forces: NDArray[np.float64], states: Sequence[int], candidates: NDArray | None = None
    ) -> GRFThreshold:
        """Pick the threshold with the best leg-average accuracy on ``forces (N, n_legs)``."""
        contacts = state_contacts(states, forces.shape[1])
        if candidates is None:
            candidates = np.unique(np.percentile(forces, np.linspace(0, 100, 401)))
        accuracy = [np.mean((forces > c) == contacts) for c in candidates]
        self.threshold = float(candidates[int(np.argmax(accuracy))])
        return self

    def predict(self, forces: NDArray[np.float64]) -> NDArray[np.int64]:
        """States of ``forces (N, n_legs)``."""
        if self.threshold is None:
            raise ValueError("GRFThreshold has no threshold: fit it or give one")
        return contact_state(forces > self.threshold)
