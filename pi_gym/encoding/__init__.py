"""Proprioceptive Image encoding: the equations as batched NumPy functions and the fast streaming encoder.

The functions below state the encoding (``docs/encoding.md``) and are the oracle of every faster path;
:class:`PIEncoder` is the fast path used inside environments and training loops.
"""

from __future__ import annotations

from .equations import (
    EPS,
    MAX_ABS,
    check_bounds,
    cymatic,
    cymatic_grid,
    local_deviation,
    normalize,
    polar_distance,
    slope_blob,
    slope_dynamics,
    slope_features,
    spike_pattern,
    triplet_pi,
)
from .streaming import NanPolicy, PIEncoder, SignalGroup

ENCODING_VERSION = 1
"""Version of the image format. Stored with datasets and weights; bumped by any change to the equations."""

__all__ = [
    "ENCODING_VERSION",
    "EPS",
    "MAX_ABS",
    "NanPolicy",
    "PIEncoder",
    "SignalGroup",
    "check_bounds",
    "cymatic",
    "cymatic_grid",
    "local_deviation",
    "normalize",
    "polar_distance",
    "slope_blob",
    "slope_dynamics",
    "slope_features",
    "spike_pattern",
    "triplet_pi",
]
