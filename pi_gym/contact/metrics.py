"""Contact-estimation metrics, as the PI paper and MI-HGNN report them, computed the same way for every model.

States are the 16-class codes of :func:`pi_gym.datasets.contact_state` (``8 LF + 4 RF + 2 LH + RH``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..datasets import state_contacts

LEGS = ("LF", "RF", "LH", "RH")
"""Leg order of the contact bits, most significant first."""


def _f1(pred: NDArray[np.bool_], true: NDArray[np.bool_]) -> float:
    """Binary F1 of the positive class; 1.0 when there is no positive in either (nothing to get wrong)."""
    tp = np.sum(pred & true)
    denominator = np.sum(pred) + np.sum(true)
    return 1.0 if denominator == 0 else float(2 * tp / denominator)


def contact_metrics(pred: ArrayLike, true: ArrayLike, legs: Sequence[str] = LEGS) -> dict[str, Any]:
    """Every metric of a set of predicted and true contact states.

    Args:
        pred: Predicted states ``(N,)`` (ints in ``[0, 2**len(legs))``).
        true: True states ``(N,)``.
        legs: Leg names, in bit order (most significant first).

    Returns:
        ``state_accuracy`` (all feet right), ``state_macro_f1`` (mean one-vs-rest F1 over the states that
        occur in ``true`` or ``pred``), ``leg_accuracy`` and ``foot_f1`` (dicts by leg, contact is the
        positive class), ``leg_avg_accuracy``, ``foot_f1_mean`` and ``samples``.

    Example:
        >>> m = contact_metrics([15, 0, 9], [15, 0, 8])
        >>> round(m["state_accuracy"], 3), m["leg_accuracy"]["RH"], m["leg_accuracy"]["LF"]
        (0.667, 0.6666666666666666, 1.0)
    """
    pred, true = np.asarray(pred, dtype=np.int64).ravel(), np.asarray(true, dtype=np.int64).ravel()
    if pred.shape != true.shape or pred.size == 0:
        raise ValueError(f"expected two equal, non-empty sets of states, got {pred.shape} and {true.shape}")
    n = len(legs)
    for name, s in (("pred", pred), ("true", true)):
        if s.min() < 0 or s.max() >= 1 << n:
            raise ValueError(f"{name} states must lie in [0, {1 << n}), got [{s.min()}, {s.max()}]")
    classes = np.union1d(pred, true)
    pred_bits, true_bits = state_contacts(pred, n), state_contacts(true, n)
    leg_accuracy = {leg: float(np.mean(pred_bits[:, i] == true_bits[:, i])) for i, leg in enumerate(legs)}
    foot_f1 = {leg: _f1(pred_bits[:, i], true_bits[:, i]) for i, leg in enumerate(legs)}
    return {
        "state_accuracy": float(np.mean(pred == true)),
        "state_macro_f1": float(np.mean([_f1(pred == c, true == c) for c in classes])),
        "leg_accuracy": leg_accuracy,
        "leg_avg_accuracy": float(np.mean(list(leg_accuracy.values()))),
        "foot_f1": foot_f1,
        "foot_f1_mean": float(np.mean(list(foot_f1.values()))),
        "samples": len(true),
    }


def steps_to_change(contact: ArrayLike) -> NDArray[np.float64]:
    """Steps from each sample to its foot's nearest contact change (a touchdown or a lift-off).

    A change between samples ``t`` and ``t + 1`` lies half a step from each, so the samples on either side
    of a change are 0.5 from it; ``inf`` where a foot's contact never changes. Where a foot is 0.5 (or 1.5)
    from a change, its contact one step (or two) earlier or later differs: a prediction off by that much in
    time is wrong at that sample.

    Args:
        contact: Contacts of one episode ``(T, n_legs)``, in time order.

    Example:
        >>> steps_to_change([[True], [True], [False], [False], [False]])[:, 0].tolist()
        [1.5, 0.5, 0.5, 1.5, 2.5]
    """
    contact = np.asarray(contact, dtype=bool)
    if contact.ndim != 2:
        raise ValueError(f"contact is one episode's (T, n_legs) bools, got shape {contact.shape}")
    steps = np.arange(len(contact))
    distance = np.full(contact.shape, np.inf)
    for leg in range(contact.shape[1]):
        changes = np.flatnonzero(np.diff(contact[:, leg].astype(np.int8))) + 0.5
        if len(changes):
            distance[:, leg] = np.min(np.abs(steps[:, None] - changes[None]), axis=1)
    return distance


def expected_calibration_error(
    prob: ArrayLike, contact: ArrayLike, legs: Sequence[str] = LEGS, bins: int = 10
) -> dict[str, float]:
    """Per-foot expected calibration error of contact probabilities, and its mean over the feet.

    For each foot the probabilities are put in ``bins`` equal-width bins of ``[0, 1]`` (1.0 in the last);
    the ECE is the mean over the bins, weighted by their share of the samples, of ``|mean probability -
    contact frequency|``. 0 is perfectly calibrated: of the steps given P(contact) = 0.8, 80 % are contacts.

    Args:
        prob: Predicted P(contact) ``(N, n_legs)`` in ``[0, 1]``.
        contact: True contacts ``(N, n_legs)`` (bools or 0/1).
        legs: Leg names, in column order.
        bins: Number of bins.

    Returns:
        The ECE by leg name, and ``"mean"`` over the legs.

    Example:
        >>> contact = [[1, 1], [1, 1], [1, 1], [1, 1], [1, 0]]  # the right foot is down 4 steps in 5
        >>> ece = expected_calibration_error([[0.8, 0.9]] * 5, contact, legs=("L", "R"))
        >>> {k: round(v, 3) for k, v in ece.items()}
        {'L': 0.2, 'R': 0.1, 'mean': 0.15}
    """
    prob, contact = np.asarray(prob, dtype=np.float64), np.asarray(contact, dtype=np.float64)
    if prob.ndim != 2 or prob.shape != contact.shape or prob.shape[1] != len(legs) or prob.shape[0] == 0:
        raise ValueError(
            f"expected probabilities and contacts of equal shape (N > 0, {len(legs)} legs), got {prob.shape} "
            f"and {contact.shape}"
        )
    if not np.all((prob >= -1e-6) & (prob <= 1 + 1e-6)):  # float32 marginals may overshoot by an ulp
        raise ValueError(f"probabilities must lie in [0, 1], got [{prob.min()}, {prob.max()}]")
    prob = np.clip(prob, 0.0, 1.0)
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    which = np.minimum((prob * bins).astype(np.int64), bins - 1)
    ece = {}
    for i, leg in enumerate(legs):
        gap = np.bincount(which[:, i], prob[:, i] - contact[:, i], minlength=bins)
        ece[leg] = float(np.sum(np.abs(gap)) / len(prob))
    return {**ece, "mean": float(np.mean(list(ece.values())))}
