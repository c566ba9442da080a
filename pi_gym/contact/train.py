"""The names ``pi_gym.contact.train`` held before training was split by job, imported from their modules.

The recipe is :mod:`pi_gym.contact.recipe`, the data windows :mod:`pi_gym.contact.windows`, the fit loop
and :func:`train_contact` :mod:`pi_gym.contact.fit`, the label-free adaptation
:mod:`pi_gym.contact.adaptation` and scoring a saved model :mod:`pi_gym.contact.evaluate`; import them from
there. This module keeps the old imports working.
"""

from __future__ import annotations

from .adaptation import teacher_probabilities, teacher_states
from .evaluate import evaluate_model, predict_split
from .fit import dataset_summary, fit, folded_normalization, train_contact
from .head import load_model
from .models import predict_logits
from .recipe import NORMALIZATIONS, READINGS, AdaptationConfig, TrainConfig, train_command
from .windows import (
    Selection,
    card_bounds,
    dataset_bounds,
    dataset_normalization,
    join_by_robot,
    keep_frictions,
    load_dataset,
    load_splits,
    normalized,
    robot_normalization,
    split_inputs,
)

__all__ = [
    "NORMALIZATIONS",
    "READINGS",
    "AdaptationConfig",
    "Selection",
    "TrainConfig",
    "card_bounds",
    "dataset_bounds",
    "dataset_normalization",
    "dataset_summary",
    "evaluate_model",
    "fit",
    "folded_normalization",
    "join_by_robot",
    "keep_frictions",
    "load_dataset",
    "load_model",
    "load_splits",
    "normalized",
    "predict_logits",
    "predict_split",
    "robot_normalization",
    "split_inputs",
    "teacher_probabilities",
    "teacher_states",
    "train_command",
    "train_contact",
]
