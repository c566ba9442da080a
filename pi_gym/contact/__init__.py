"""Contact estimation: rollout datasets, ConcatCNN and baselines, training, metrics, pretrained heads."""

from __future__ import annotations

from .baselines import GRFThreshold
from .data import RolloutDataset, contact_state, pi_tiles, tile_names
from .head import ContactHead, load_model, pretrained_names, save_model
from .metrics import contact_metrics
from .models import ConcatCNN, LinCNN, WindowMLP, contact_probabilities
from .train import TrainConfig, evaluate_model, train_contact

__all__ = [
    "ConcatCNN",
    "ContactHead",
    "GRFThreshold",
    "LinCNN",
    "RolloutDataset",
    "TrainConfig",
    "WindowMLP",
    "contact_metrics",
    "contact_probabilities",
    "contact_state",
    "evaluate_model",
    "load_model",
    "pi_tiles",
    "pretrained_names",
    "save_model",
    "tile_names",
    "train_contact",
]
