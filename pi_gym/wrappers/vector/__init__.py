"""Vector versions of the PI wrappers, under the same names (as Gymnasium's ``wrappers.vector``)."""

from __future__ import annotations

from .pi import PIVectorObservation

__all__ = ["PIVectorObservation"]
