"""pi-gym: Proprioceptive Images for legged-robot reinforcement learning."""

from __future__ import annotations

from .bounds import Bounds
from .calibration import calibrate
from .encoding import ENCODING_VERSION, PIEncoder, SignalGroup
from .morphology import Leg, Morphology
from .registration import make, make_vec, register_envs
from .signals import DEFAULT_SIGNALS, SIGNALS
from .wrappers import PIObservation, PIVectorObservation, ProprioObservation
from .wrappers.config import EncodingConfig

__version__ = "0.1.0"

register_envs()

__all__ = [
    "DEFAULT_SIGNALS",
    "ENCODING_VERSION",
    "SIGNALS",
    "Bounds",
    "EncodingConfig",
    "Leg",
    "Morphology",
    "PIEncoder",
    "PIObservation",
    "PIVectorObservation",
    "ProprioObservation",
    "SignalGroup",
    "__version__",
    "calibrate",
    "make",
    "make_vec",
]
