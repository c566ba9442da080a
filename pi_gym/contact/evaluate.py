"""Score a saved contact model on a dataset directory, as ``pi-gym eval-contact`` does."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from ..bounds import Bounds
from ..datasets import RolloutDataset
from .head import load_model
from .metrics import contact_metrics
from .models import predict_logits
from .windows import Selection, split_inputs


def evaluate_model(
    name_or_dir: str | Path,
    data: str | Path,
    split: str = "test",
    frictions: Sequence[float] | None = None,
    gaits: Sequence[str] | None = None,
    log: Callable[[str], None] = print,
    bounds: Bounds | None = None,
    stride: int | None = None,
) -> dict[str, Any]:
    """Metrics of a saved model on a dataset directory.

    Args:
        name_or_dir: A saved model directory or the name of a bundled head.
        data: A dataset directory.
        split: ``"all"`` episodes, or the ``"train"``, ``"val"`` or ``"test"`` part of the model's split.
        frictions: Keep only episodes on these frictions.
        gaits: Keep only these gaits (default: the model's training gaits).
        bounds: The bounds a PI model encodes with (default: its card's for the dataset's robot).
        stride: Score every ``stride``-th step (1: every step; default: the card's evaluation stride).
        log: Where messages go.

    The windows are those of :class:`~pi_gym.contact.windows.Selection`, which says each argument in full. A
    raw-window model reads the dataset's robot with its card's statistics for it: pooled, as it was
    saved, or, normalized per robot, the robot's own; a robot a per-robot card does not know, with the
    evaluated windows' own mean and std (logged).

    Example:
        >>> evaluate_model("b2", "data/b2", stride=1)["state_accuracy"]  # doctest: +SKIP
    """
    selection = Selection(data, split, frictions, gaits, stride, bounds)  # type: ignore[arg-type]
    predicted, states, dataset = predict_split(name_or_dir, selection, log)
    log(f"scored {len(states)} samples of {len(dataset.episodes)} {split} episodes")
    return contact_metrics(predicted, states)


def predict_split(
    name_or_dir: str | Path, selection: Selection | str | Path, log: Callable[[str], None] = print
) -> tuple[NDArray[np.int64], NDArray[np.int64], RolloutDataset]:
    """What :func:`evaluate_model` scores: the predicted and true contact states of the windows it takes.

    The windows of ``selection`` (a dataset directory: its test split) end at the card's ``first`` step of
    each episode of the returned dataset (in its order), every ``stride`` steps (by default the card's
    ``eval_stride``); of a model split by window, only those of the split
    (:meth:`~pi_gym.contact.windows.WindowSplit.keep`).

    Example:
        >>> predicted, states, test = predict_split("runs/b2", "data/b2")  # doctest: +SKIP
        >>> (predicted != states).mean()  # doctest: +SKIP
    """
    model, card = load_model(name_or_dir)
    x, states, dataset = split_inputs(model, card, selection, log)
    return predict_logits(model, torch.from_numpy(x)).argmax(1).numpy(), states, dataset
