"""Contact estimation: the ConcatCNN and its baselines, training, metrics, pretrained heads (needs torch).

The data they learn from is :mod:`pi_gym.datasets` (torch-free): rollout shards, the reader, the 16-class
contact code and the PI tiles.
"""

from __future__ import annotations

from .baselines import GRFThreshold
from .head import ContactHead, load_model, pretrained_names, save_model
from .inputs import ModelInput, model_inputs, model_windows, vertical_forces
from .metrics import contact_metrics, expected_calibration_error
from .models import MODELS, ConcatCNN, LightCNN, LinCNN, WindowMLP, contact_probabilities
from .train import TrainConfig, evaluate_model, train_contact

__all__ = [
    "MODELS",
    "ConcatCNN",
    "ContactHead",
    "GRFThreshold",
    "LightCNN",
    "LinCNN",
    "ModelInput",
    "TrainConfig",
    "WindowMLP",
    "contact_metrics",
    "contact_probabilities",
    "evaluate_model",
    "expected_calibration_error",
    "load_model",
    "model_inputs",
    "model_windows",
    "pretrained_names",
    "save_model",
    "train_contact",
    "vertical_forces",
]
