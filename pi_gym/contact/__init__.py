"""Contact estimation: the ConcatCNN and its baselines, training, metrics, pretrained heads (needs torch).

Training is split by job: :mod:`~pi_gym.contact.recipe` (:class:`TrainConfig`, its research knobs
:class:`AdaptationConfig`), :mod:`~pi_gym.contact.windows` (splits and data windows),
:mod:`~pi_gym.contact.fit` (the fit loop, :func:`train_contact`), :mod:`~pi_gym.contact.adaptation`
(label-free adaptation to a robot without contact labels) and :mod:`~pi_gym.contact.evaluate`; a saved
model's card is a :class:`ModelCard` (:mod:`~pi_gym.contact.card`). The data they learn from is
:mod:`pi_gym.datasets` (torch-free): rollout shards, the reader, the 16-class contact code and the PI tiles.
"""

from __future__ import annotations

from .baselines import GRFThreshold
from .card import SCHEMA_VERSION, ModelCard
from .evaluate import evaluate_model
from .fit import train_contact, trained_or_reused
from .head import ContactHead, load_model, pretrained_names, save_model
from .inputs import ModelInput, model_inputs, model_windows, vertical_forces
from .metrics import contact_metrics, expected_calibration_error
from .models import MODELS, ConcatCNN, LightCNN, LinCNN, WindowMLP, contact_probabilities
from .recipe import AdaptationConfig, TrainConfig

__all__ = [
    "MODELS",
    "SCHEMA_VERSION",
    "AdaptationConfig",
    "ConcatCNN",
    "ContactHead",
    "GRFThreshold",
    "LightCNN",
    "LinCNN",
    "ModelCard",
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
    "trained_or_reused",
    "vertical_forces",
]
