"""The non-learned baseline: a threshold on each foot's vertical ground-reaction force.

The threshold is swept on the training split (the value with the best leg-average accuracy wins) and applied
to every foot. It reads the ``foot_force`` signal, the force a foot sensor (or a torque-based estimate)
reports, with the dataset's sensor noise; in simulation this is close to the quantity the labels come from,
so it is an optimistic reference for robots that have such a sensor, and no option for those that do not.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..datasets import contact_state, state_contacts
from .inputs import ModelInput


class GRFThreshold:
    """Contact where the vertical foot force exceeds one threshold, swept on training data.

    Its inputs are :func:`~pi_gym.contact.inputs.vertical_forces`.

    Example:
        >>> f = np.array([[0.0, 50, 3, 80]]); s = GRFThreshold().fit(f, [5]).threshold
        >>> GRFThreshold(threshold=s).predict(np.array([[1.0, 60, 2, 90]])).tolist()
        [5]
    """

    kind = "grf_threshold"
    input_kind = ModelInput.FOOT_FORCE

    def __init__(self, threshold: float | None = None) -> None:
        self.threshold = threshold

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
