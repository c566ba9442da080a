"""Score a saved contact model on a dataset directory, as ``pi-gym eval-contact`` does, or on its test split.

Windows are scored a group of episodes at a time (:func:`grouped_logits`), as training scores a card's test
split, so that every step of a large test split fits in memory; :func:`rescore` scores a card's test split
again at every step.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from ..bounds import Bounds
from ..datasets import RolloutDataset
from ..provenance import code_version
from .card import ModelCard
from .head import CARD, load_model, model_dir
from .metrics import contact_metrics
from .models import batched_logits
from .windows import Selection, Windows, split_groups

BATCH = 1024
"""Windows per forward pass of :func:`grouped_logits`, as :func:`~pi_gym.contact.models.predict_logits`'s."""


def grouped_logits(
    model: nn.Module, groups: Iterable[Windows], batch_size: int = BATCH
) -> tuple[torch.Tensor, NDArray[np.int64]]:
    """Logits of windows given a group at a time, and their true states: as of all the windows at once.

    The model reads the windows in evaluation mode in batches of ``batch_size`` that run on across the
    groups' ends, the batches of :func:`~pi_gym.contact.models.predict_logits` of all of them, so its logits
    are theirs bit for bit; only the logits and states are kept of each group.

    Raises:
        ValueError: If the groups hold no window.

    Example:
        >>> from pi_gym.contact.models import get_model, predict_logits
        >>> model = get_model("mlp").for_inputs(torch.randn(64, 10, 54), 10)
        >>> x, states = np.random.randn(5, 10, 54).astype(np.float32), np.arange(5)
        >>> logits, true = grouped_logits(model, [(x[:2], states[:2]), (x[2:], states[2:])], batch_size=2)
        >>> torch.equal(logits, predict_logits(model, torch.from_numpy(x), 2)), true.tolist()
        (True, [0, 1, 2, 3, 4])
    """
    model.eval()
    logits, states, left = [], [], None
    for x, y in groups:
        x = x if left is None else np.concatenate([left, x])
        whole = len(x) - len(x) % batch_size
        if whole:
            logits.append(batched_logits(model, torch.from_numpy(x[:whole]), batch_size))
        states.append(y)
        left = x[whole:].copy() if whole < len(x) else None  # a copy: the group is let go
    if left is not None:
        logits.append(batched_logits(model, torch.from_numpy(left), batch_size))
    if not logits:
        raise ValueError("there is no window to score")
    return torch.cat(logits), np.concatenate(states)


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
    (:meth:`~pi_gym.contact.windows.WindowSplit.keep`). They are read a group of episodes at a time
    (:func:`~pi_gym.contact.windows.split_groups`, :func:`grouped_logits`).

    Example:
        >>> predicted, states, test = predict_split("runs/b2", "data/b2")  # doctest: +SKIP
        >>> (predicted != states).mean()  # doctest: +SKIP
    """
    model, card = load_model(name_or_dir)
    groups, dataset = split_groups(model, card, selection, log)
    logits, states = grouped_logits(model, groups)
    return logits.argmax(1).numpy(), states, dataset


def rescore(name_or_dir: str | Path, log: Callable[[str], None] = print) -> dict[str, Any]:
    """A saved model's metrics on its card's own test split at every step, as training scores it today.

    The test split of each directory of the card's ``training.data`` (paths as the card holds them: those of
    the bundled heads are relative to a pi-gym checkout), its windows at every step from the card's
    ``first`` on and its ``reset_steps``, pooled: the card's ``metrics["test"]`` of a training with
    ``eval_stride`` 1, the default, for a card scored on strided windows (which can fall at one phase of a
    periodic gait and overstate the accuracy).

    Returns:
        The :func:`~pi_gym.contact.contact_metrics` of the pooled windows, with ``episodes`` (test episodes),
        ``stride`` (1) and ``by_data``: each directory's own metrics and test episodes (a robot's, a
        behaviour's), as ``pi-gym eval-contact --data <dir> --stride 1`` scores them.

    Example:
        >>> metrics = rescore("b2")  # from a checkout with the card's data  # doctest: +SKIP
        >>> metrics["stride"], metrics["by_data"]["data/b2-mpc2"]["episodes"]  # doctest: +SKIP
        (1, ...)
    """
    data = load_model(name_or_dir)[1].training.config.data
    scored = [predict_split(name_or_dir, Selection(d, "test", stride=1), log) for d in data]
    predicted, states = (np.concatenate(a) for a in zip(*[(p, s) for p, s, _ in scored], strict=True))
    episodes = sum(len(test.episodes) for *_, test in scored)
    log(f"scored {len(states)} samples of {episodes} test episodes of {len(data)} directories")
    by_data = {
        str(d): {**contact_metrics(p, s), "episodes": len(test.episodes)}
        for d, (p, s, test) in zip(data, scored, strict=True)
    }
    return {**contact_metrics(predicted, states), "episodes": episodes, "stride": 1, "by_data": by_data}


def rescore_card(
    name_or_dir: str | Path,
    command: str,
    code: dict[str, Any] | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Score a saved model's card's test split again at every step (:func:`rescore`), into the card.

    The card's ``metrics["test"]`` becomes the new metrics, with the ``command`` that scored them and the
    ``code`` (default :func:`~pi_gym.provenance.code_version`; a command rescoring several cards takes it
    once, before it writes any), and its ``eval_stride`` 1, their stride, so that its training command scores
    them again. The card's scores of parts of its split (``metrics["test_*"]``:
    strided, or from a later step) leave it, as ``by_data`` scores each directory now; the other metrics
    (``agreement``) stay. A bundled head's card is rewritten in place (in a checkout installed for
    development).

    Returns:
        ``{"strided": the card's old test metrics, "every_step": the new ones}``.

    Example:
        >>> rescore_card("quadrupeds", "python benchmarks/contact_head.py --rescore")  # doctest: +SKIP
    """
    path = model_dir(name_or_dir) / CARD
    card = json.loads(path.read_text())
    test = {**rescore(name_or_dir, log), "command": command, "code": code or code_version()}
    kept = {
        key: value for key, value in card["metrics"].items() if not key.startswith("test_") and key != "test"
    }
    ModelCard.from_dict(
        {**card, "training": {**card["training"], "eval_stride": 1}, "metrics": {"test": test, **kept}}
    ).to_json(path)
    return {"strided": card["metrics"]["test"], "every_step": test}
