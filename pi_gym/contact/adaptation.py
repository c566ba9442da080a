"""Label-free adaptation: train a contact model for a robot whose contacts nobody recorded.

A user needs it to bring a head to a new robot known only by its logs (joint and IMU signals, no contact
sensors). A *teacher*, a model trained on robots whose contacts are known, labels the new robot's windows;
a teacher of ``lead`` > 0 sees that many samples after the step it labels, which a head cannot (an env has
no later samples), so it labels better than a head would. The new robot's train and validation episodes
then join training with the teacher's states, and the student, a head, has read the new robot. Several
teachers (other seeds) vote by their mean probabilities, a confidence threshold keeps the labels they
agree on, and a student of ``lead`` > 0 is a teacher again for another round.

The knobs are :class:`~pi_gym.contact.recipe.AdaptationConfig`'s (``unlabelled``, ``teacher``, ``lead``,
``unlabelled_stride``, ``teacher_confidence``), a :class:`~pi_gym.contact.recipe.TrainConfig`'s
``adaptation``; ``pi-gym train-contact --unlabelled DIR --teacher RUN`` and
``benchmarks/cross_robot.py --adapt`` run it, and docs/contact.md tells how well it does. No contact of the
new robot is read, except to score the student on its test episodes (``metrics.test_unlabelled``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from os import PathLike
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from ..datasets import RolloutDataset
from .head import load_model
from .inputs import ModelInput, model_inputs
from .models import predict_logits
from .windows import TrainingData, Windows, card_bounds, keep_frictions, robot_normalization


def teacher_states(
    teacher: str | Path | Sequence[str | Path],
    dataset: RolloutDataset,
    first: int | None = None,
    stride: int = 1,
    reset_steps: int = 0,
    log: Callable[[str], None] = print,
    lead: int = 0,
    confidence: float = 0.0,
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Saved models' contact states for the windows of ``dataset`` that :func:`model_inputs` takes.

    The labelled steps are those of ``dataset``'s windows with ``first``, ``stride``, ``reset_steps`` and
    ``lead`` (the student's), whatever the teacher's own window; a teacher of ``lead`` > 0 (its card's)
    sees that many steps after each and cannot label an episode's last ones. On a robot the teacher was not
    trained on it calibrates on ``dataset``'s own signals: PIs encoded with their percentile bounds, raw
    windows normalized with their own mean and std. No true contact is read. Several teachers vote: a
    window's state is the most probable one of their mean probabilities (each at its card's temperature),
    over the windows all of them label; with ``confidence``, only over those whose state has at least that
    mean probability.

    Returns:
        The states of the labelled windows, and a mask over all of ``dataset``'s windows (those of
        :func:`model_inputs` with ``lead``) of the ones labelled.

    Example:
        >>> new = RolloutDataset("data/new")  # doctest: +SKIP
        >>> states, labelled = teacher_states("runs/teacher", new)  # doctest: +SKIP
        >>> x, _ = model_inputs(ModelInput.RAW_WINDOWS, new, None, None, 1)  # doctest: +SKIP
        >>> len(x[labelled]) == len(states)  # doctest: +SKIP
        True
        >>> vote, _ = teacher_states(["runs/teacher", "runs/teacher-seed-1"], new)  # doctest: +SKIP
    """
    teachers = [teacher] if isinstance(teacher, (str, PathLike)) else list(teacher)
    if not teachers:
        raise ValueError("teacher_states needs at least one teacher, got none")
    first = dataset.window - 1 if first is None else first
    votes = []
    for one in teachers:
        probabilities, labelled = teacher_probabilities(one, dataset, first, stride, reset_steps, log, lead)
        every = np.full((len(labelled), probabilities.shape[1]), np.nan)
        every[labelled] = probabilities
        votes.append(every)
    mean = np.mean(votes, axis=0)
    labelled = ~np.isnan(mean[:, 0])
    labelled[labelled] = mean[labelled].max(1) >= confidence
    return mean[labelled].argmax(1), labelled


def teacher_probabilities(
    teacher: str | Path,
    dataset: RolloutDataset,
    first: int,
    stride: int,
    reset_steps: int,
    log: Callable[[str], None],
    lead: int,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """One teacher's state probabilities ``(labelled, states)`` at its card's temperature, and its mask."""
    model, card = load_model(teacher)
    kind, seeing = model.input_kind, card.training.config.adaptation.lead
    seen = dataset.windowed(card.window, card.signals)
    bounds = card_bounds(card, seen, log) if kind is ModelInput.PI_TILES else None
    x = model_inputs(kind, seen, bounds, first, stride, reset_steps, seeing)[0]
    if kind is ModelInput.RAW_WINDOWS:
        robot_normalization(model, card, dataset.robot, x, log)
    steps = [[dataset.labelled_steps(e.steps, first, stride, reset_steps, n) for n in (lead, seeing)]
             for e in dataset.episodes]  # fmt: skip
    labelled = np.concatenate([np.isin(mine, its) for mine, its in steps])
    kept = np.concatenate([np.isin(its, mine) for mine, its in steps])
    logits = predict_logits(model, torch.from_numpy(x[kept])) / card.temperature
    return torch.softmax(logits, 1).double().numpy(), labelled


def teacher_windows(data: TrainingData, part: str, log: Callable[[str], None] = print) -> Windows:
    """The windows of the unlabelled robots' ``part`` episodes that the teachers label, and their states.

    The teachers read the noisy signals, on ``config.frictions``, every ``unlabelled_stride`` steps; each
    labelled window is taken once per reading of ``config.readings``, with the same state.

    Example:
        >>> data = TrainingData.load(TrainConfig(("data/go1",), adaptation=AdaptationConfig(
        ...     unlabelled=("data/go2",), teacher=("runs/teacher",))))  # doctest: +SKIP
        >>> x, states = teacher_windows(data, "train")  # doctest: +SKIP
    """
    config, knobs = data.config, data.config.adaptation
    clean = [r == "clean" for r in config.readings]
    stride, xs, ys = knobs.unlabelled_stride or config.stride, [], []
    for parts in data.unlabelled:
        dataset = keep_frictions(parts[part], config.frictions)
        states, labelled = teacher_states(
            knobs.teacher, dataset, config.first, stride, config.reset_steps, log, knobs.lead,
            knobs.teacher_confidence,
        )  # fmt: skip
        x, _ = data.windows([(dataset.reading(clean=c), stride) for c in clean])
        xs.append(x[np.tile(labelled, len(clean))])
        ys.append(np.tile(states, len(clean)))
    return np.concatenate(xs), np.concatenate(ys)
