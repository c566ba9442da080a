"""Gymnasium wrappers: raw proprioception (:class:`ProprioObservation`) and Proprioceptive Images.

Extraction and encoding are separate stages, one module each: :mod:`.proprio` turns an env's state into
one raw sample vector per step and can run anywhere, e.g. inside vector-env workers; :mod:`.encoder`
encodes a batch of sample streams into images and owns the histories and autoreset; :mod:`.pi` is the
single-env wrapper, :mod:`.vector` the vector one and :mod:`.sb3` the Stable-Baselines3 one (imported
only by itself: it needs stable-baselines3), all thin around the encoder. :mod:`.config` holds
:class:`EncodingConfig`, the settings every one of them takes whole.
"""

from __future__ import annotations

from .config import EncodingConfig
from .encoder import BatchEncoder
from .pi import PIObservation
from .proprio import ProprioObservation
from .vector import PIVectorObservation

__all__ = [
    "BatchEncoder",
    "EncodingConfig",
    "PIObservation",
    "PIVectorObservation",
    "ProprioObservation",
]
