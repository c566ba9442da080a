"""pi-gym: Proprioceptive Images for legged-robot reinforcement learning."""

from __future__ import annotations

from .encoding import ENCODING_VERSION, PIEncoder, SignalGroup

__version__ = "0.1.0"

__all__ = ["ENCODING_VERSION", "PIEncoder", "SignalGroup", "__version__"]
