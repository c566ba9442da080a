"""Temperature scaling: the softmax temperature that makes a contact model's probabilities honest.

Dividing the logits by one temperature ``T`` keeps every argmax (so every state accuracy) and moves the
probabilities towards (``T > 1``) or away from (``T < 1``) uniform; ``T`` is chosen on validation data by
the softmax cross-entropy, as Guo et al. 2017 do, and judged by the per-foot expected calibration error
(:func:`~pi_gym.contact.metrics.expected_calibration_error`) on other data.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from ..datasets import state_contacts
from .metrics import expected_calibration_error
from .models import contact_probabilities

TEMPERATURES = tuple(float(t) for t in np.round(np.arange(0.5, 3.0001, 0.05), 2))
"""The temperatures :func:`fit_temperature` tries."""


def fit_temperature(logits: torch.Tensor, states: torch.Tensor) -> float:
    """The temperature of :data:`TEMPERATURES` with the least cross-entropy of ``logits`` against ``states``.

    Example:
        >>> logits = torch.tensor([[2.0, 0.0]] * 4)  # P(state 0) = 0.88, but it is right 3 times in 4
        >>> fit_temperature(logits, torch.tensor([0, 0, 0, 1]))  # 2 / T = ln 3: P = 0.75
        1.8
    """
    with torch.no_grad():
        losses = [float(torch.nn.functional.cross_entropy(logits / t, states)) for t in TEMPERATURES]
    return TEMPERATURES[int(np.argmin(losses))]


def calibration_errors(
    logits: torch.Tensor, states: torch.Tensor, temperature: float, legs: Sequence[str]
) -> dict[str, Any]:
    """Per-foot ECE of ``logits`` against the true ``states`` as they are and at ``temperature``."""
    contact = state_contacts(states.numpy(), len(legs))
    return {
        label: expected_calibration_error(contact_probabilities(logits / t, len(legs)).numpy(), contact, legs)
        for label, t in (("ece", 1.0), ("ece_at_temperature", temperature))
    }
