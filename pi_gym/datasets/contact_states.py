"""The 16-class contact state: one bit per leg, the first leg most significant.

Every part of pi-gym that turns per-leg contacts into a class or back uses these two functions (the torch
marginals of :func:`pi_gym.contact.models.contact_probabilities` are built from :func:`state_contacts`), so
the bit order is written once: for legs LF, RF, LH, RH, ``state = 8 LF + 4 RF + 2 LH + RH``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _weights(n_legs: int) -> NDArray[np.int64]:
    """Bit weight of each leg, first leg most significant: ``[8, 4, 2, 1]`` for four legs."""
    return 1 << np.arange(n_legs - 1, -1, -1, dtype=np.int64)


def contact_state(contact: ArrayLike) -> NDArray[np.int64]:
    """The contact state of per-leg contacts ``(..., n_legs)``: bit ``n_legs - 1 - i`` is leg ``i``.

    Example:
        >>> int(contact_state(np.array([True, False, False, True])))  # LF and RH down
        9
    """
    contact = np.asarray(contact, dtype=np.int64)
    return contact @ _weights(contact.shape[-1])


def state_contacts(states: ArrayLike, n_legs: int = 4) -> NDArray[np.bool_]:
    """Per-leg contacts ``(..., n_legs)`` of contact states ``(...)``: the inverse of :func:`contact_state`.

    Example:
        >>> state_contacts([9, 15]).tolist()
        [[True, False, False, True], [True, True, True, True]]
    """
    states = np.asarray(states, dtype=np.int64)
    return (states[..., None] & _weights(n_legs)) != 0
