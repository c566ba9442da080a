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

from .data import RolloutDataset, contact_state


def vertical_forces(
    dataset: RolloutDataset, first: int | None = None, stride: int = 1
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertical foot forces ``(N, n_legs)`` (``foot_force/<leg>/z``, base frame) and the true states.

    Taken at the steps where the windows of a dataset with the same ``first`` and ``stride`` end.
    """
    if "foot_force" not in dataset.signals:
        raise ValueError(f"the GRF baseline needs the foot_force signal; the dataset reads {dataset.signals}")
    names = dataset.layout.feature_names
    columns = [names.index(f"foot_force/{leg.name}/z") for leg in dataset.layout.morphology.legs]
    x, contact = dataset.samples(first, stride)
    return x[:, columns], contact_state(contact)


class GRFThreshold:
    """Contact where the vertical foot force exceeds one threshold, swept on training data.

    Example:
        >>> f = np.array([[0.0, 50, 3, 80]]); s = GRFThreshold().fit(f, [5]).threshold
        >>> GRFThreshold(threshold=s).predict(np.array([[1.0, 60, 2, 90]])).tolist()
        [5]
    """

    kind = "grf_threshold"

    def __init__(self, threshold: float | None = None) -> None:
        self.threshold = threshold

    def fit(
        self, forces: NDArray[np.float64], states: Sequence[int], candidates: NDArray | None = None
    ) -> GRFThreshold:
        """Pick the threshold with the best leg-average accuracy on ``forces (N, n_legs)``."""
        n = forces.shape[1]
        bits = (np.asarray(states)[:, None] >> np.arange(n - 1, -1, -1)) & 1 == 1
        if candidates is None:
            candidates = np.unique(np.percentile(forces, np.linspace(0, 100, 401)))
        accuracy = [np.mean((forces > c) == bits) for c in candidates]
        self.threshold = float(candidates[int(np.argmax(accuracy))])
        return self

    def predict(self, forces: NDArray[np.float64]) -> NDArray[np.int64]:
        """States of ``forces (N, n_legs)``."""
        if self.threshold is None:
            raise ValueError("GRFThreshold has no threshold: fit it or give one")
        return contact_state(forces > self.threshold)
