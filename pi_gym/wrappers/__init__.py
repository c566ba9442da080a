"""Gymnasium wrappers: raw proprioception (:class:`ProprioObservation`) and Proprioceptive Images.

Extraction and encoding are separate stages, one module each: :mod:`.proprio` turns an env's state into
one raw sample vector per step and can run anywhere, e.g. inside vector-env workers; :mod:`.encoder`
encodes a batch of sample streams into images and owns the histories and autoreset; :mod:`.pi` is the
single-env wrapper and :mod:`.vector` the vector one, both thin around the encoder.
"""

from __future__ import annotations

from ..bounds import calibrate
from .encoder import BatchEncoder
from .pi import PIObservation
from .proprio import ProprioObservation
from .vector import PIVectorObservation

__all__ = ["BatchEncoder", "PIObservation", "PIVectorObservation", "ProprioObservation", "calibrate"]
