"""Contact estimation: rollout datasets (collection, HDF5 format, readers)."""

from __future__ import annotations

from .data import RolloutDataset, contact_state

__all__ = ["RolloutDataset", "contact_state"]
