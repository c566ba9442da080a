"""Train a contact classifier: the fit loop, and :func:`train_contact`, which trains, scores and saves one.

:func:`fit` trains a model with a run's optimisation recipe (:class:`~pi_gym.contact.recipe.TrainConfig`);
:func:`train_contact` builds the run's windows (:class:`~pi_gym.contact.windows.TrainingData`, with the
teachers' labels of unlabelled robots, :mod:`pi_gym.contact.adaptation`), fits, fits a softmax
temperature, scores the test split and saves the model with its :class:`~pi_gym.contact.card.ModelCard`.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from ..datasets import RolloutDataset
from ..encoding import ENCODING_VERSION
from ..provenance import differences
from ..timing import DEFAULT_CONTROL_DT
from .adaptation import teacher_windows
from .calibration import calibration_errors, fit_temperature
from .card import DatasetRecord, ModelCard, ModelSpec, TrainingRecord
from .evaluate import grouped_logits
from .head import save_model, set_normalization
from .metrics import contact_metrics
from .models import get_model, predict_logits
from .recipe import TrainConfig, settings, train_command
from .windows import TrainingData, Windows, join_by_robot

Tensors = tuple[torch.Tensor, torch.Tensor]
"""Model inputs and their true contact states, as tensors."""


def fit(
    model: nn.Module,
    train: Tensors,
    val: Tensors,
    config: TrainConfig,
    out: Path | None = None,
    progress: bool = True,
) -> list[dict[str, float]]:
    """Train ``model`` in place with the paper's recipe; keep the weights of the best validation loss.

    With ``config.adaptation.average_last``, keep the mean of the last epochs' weights instead. Writes
    ``metrics.csv`` (one row per epoch) and TensorBoard logs under ``out`` when given.

    Returns:
        The per-epoch history: losses, validation accuracy, learning rate and seconds.

    Example:
        >>> model = get_model("mlp").for_inputs(torch.randn(64, 10, 54), 10)
        >>> data = torch.randn(64, 10, 54), torch.randint(0, 16, (64,))
        >>> [row["epoch"] for row in fit(model, data, data, TrainConfig(("d",), epochs=2), progress=False)]
        [1, 2]
    """
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimiser, factor=config.factor, patience=config.patience
    )
    writer = _summary_writer(out)
    history: list[dict[str, float]] = []
    best, best_state = float("inf"), copy.deepcopy(model.state_dict())
    averaged = config.adaptation.average_last
    summed: dict[str, torch.Tensor] | None = None
    x, y = train
    for epoch in range(1, config.epochs + 1):
        start = time.perf_counter()
        model.train()
        order = torch.randperm(len(y), generator=generator)
        total = 0.0
        batches = range(0, len(y), config.batch_size)
        for i in tqdm(batches, desc=f"epoch {epoch}/{config.epochs}", disable=not progress, leave=False):
            index = order[i : i + config.batch_size]
            loss = nn.functional.cross_entropy(model(x[index]), y[index])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(index)
        logits = predict_logits(model, val[0])
        val_loss = float(nn.functional.cross_entropy(logits, val[1]))
        scheduler.step(val_loss)
        row = {
            "epoch": epoch,
            "train_loss": total / len(y),
            "val_loss": val_loss,
            "val_state_accuracy": float((logits.argmax(1) == val[1]).float().mean()),
            "lr": optimiser.param_groups[0]["lr"],
            "seconds": time.perf_counter() - start,
        }
        history.append(row)
        if val_loss < best:
            best, best_state = val_loss, copy.deepcopy(model.state_dict())
        if epoch > config.epochs - averaged:  # the last epochs' weights, summed
            last = {k: v.detach().clone() for k, v in model.state_dict().items()}
            summed = last if summed is None else {k: summed[k] + v for k, v in last.items()}
        if writer is not None:
            for key, value in row.items():
                if key != "epoch":
                    writer.add_scalar(key, value, epoch)
        if out is not None:
            _write_csv(out / "metrics.csv", history)
        if progress:
            tqdm.write(
                f"epoch {epoch}: train loss {row['train_loss']:.4f}, val loss {val_loss:.4f}, "
                f"val state accuracy {row['val_state_accuracy']:.4f}, {row['seconds']:.0f} s"
            )
    if writer is not None:
        writer.close()
    if summed is not None:  # their mean; integer buffers (counters) as the last epoch left them
        best_state = {k: v / averaged if v.is_floating_point() else last[k] for k, v in summed.items()}
    model.load_state_dict(best_state)
    return history


def _summary_writer(out: Path | None) -> Any:
    if out is None:
        return None
    from torch.utils.tensorboard import SummaryWriter  # imported here: TensorBoard is slow to import

    return SummaryWriter(str(out / "tensorboard"))


def _write_csv(path: Path, rows: list[dict[str, float]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def train_contact(
    config: TrainConfig, out: str | Path, progress: bool = True, log: Callable[[str], None] = print
) -> ModelCard:
    """Train one model on ``config.data``, evaluate it on the test split, save it with its card in ``out``.

    Returns:
        The card, whose ``metrics`` hold the test metrics.

    Example:
        >>> card = train_contact(TrainConfig(("data/b2",), model="mlp"), "runs/b2-mlp")  # doctest: +SKIP
        >>> card.metrics["test"]["state_accuracy"]  # doctest: +SKIP
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    data = TrainingData.load(config)
    train, val = (_tensors(_training_windows(data, part, log)) for part in ("train", "val"))
    log(
        f"{config.model}: {len(train[1])} training, {len(val[1])} validation windows "
        f"({time.perf_counter() - start:.0f} s to build)"
    )
    torch.manual_seed(config.seed)
    model = get_model(config.model).for_inputs(train[0], config.window_length, **(config.model_config or {}))
    start = time.perf_counter()
    history = fit(model, train, val, config, out, progress)
    record = TrainingRecord(
        config, train_windows=len(train[1]), val_windows=len(val[1]),
        seconds=round(time.perf_counter() - start, 1), epochs_run=len(history),
        best_val_loss=min(h["val_loss"] for h in history), torch_threads=torch.get_num_threads(),
        command=train_command(config, out, torch.get_num_threads()),
    )  # fmt: skip
    card = _card(model, data, record, val)
    if card.normalization:  # saved as the first robot's model
        set_normalization(model, card.normalization[card.robots[0]])
    save_model(model, card, out)
    for split, m in card.metrics.items():
        log(
            f"{split}: {m['samples']} windows, state accuracy {m['state_accuracy']:.4f}, foot F1 "
            f"{m['foot_f1_mean']:.4f}"
        )
    return card


def trained_or_reused(config: TrainConfig, out: str | Path, log: Callable[[str], None] = print) -> ModelCard:
    """The card of ``config``'s model in ``out``: one a training of the same config left there, or a new one.

    A script that trains many models into a scratch folder resumes with it; :func:`train_contact` trains
    (no progress bar) where ``out`` has no card.

    Raises:
        ValueError: If ``out`` holds a model trained with another config (each setting that differs is named).

    Example:
        >>> card = trained_or_reused(TrainConfig(("data/b2",), model="mlp"), "runs/b2-mlp")  # doctest: +SKIP
    """
    out = Path(out)
    if not (out / "card.json").is_file():
        return train_contact(config, out, progress=False, log=log)
    card = ModelCard.from_json(out / "card.json")
    saved, asked = (
        json.loads(json.dumps({n: v for n, v, _ in settings(c)})) for c in (card.training.config, config)
    )
    if saved != asked:
        raise ValueError(
            f"{out} holds a model trained with another config ({differences(saved, asked)}); train into "
            "another folder, or move it away"
        )
    return card


def _training_windows(data: TrainingData, part: str, log: Callable[[str], None]) -> Windows:
    """The windows of ``part`` (train or val) of the labelled data, then those the teachers label."""
    windows = [data.labelled(part)] + ([teacher_windows(data, part, log)] if data.unlabelled else [])
    return np.concatenate([x for x, _ in windows]), np.concatenate([y for _, y in windows])


def _tensors(windows: Windows) -> Tensors:
    return torch.from_numpy(windows[0]), torch.from_numpy(windows[1])


def _card(model: nn.Module, data: TrainingData, record: TrainingRecord, val: Tensors) -> ModelCard:
    """The card of ``model`` fitted on ``data``: its test metrics and a temperature fitted on ``val``.

    The test windows, every ``eval_stride`` steps, are read a group of episodes at a time
    (:func:`~pi_gym.contact.evaluate.grouped_logits`).
    """
    config, first = data.config, data.dirs[0]["train"]
    test_logits, test_states = grouped_logits(model, data.grouped(data.parts("test"), "test"))
    temperature = fit_temperature(predict_logits(model, val[0]), val[1])
    metrics = {"test": contact_metrics(test_logits.argmax(1).numpy(), test_states)}
    if data.unlabelled:  # scored with the true contacts, which training never read
        tests = data.grouped([(d["test"], config.eval_stride) for d in data.unlabelled])
        logits, states = grouped_logits(model, tests)
        metrics["test_unlabelled"] = contact_metrics(logits.argmax(1).numpy(), states)
    legs = [leg.name for leg in first.layout.morphology.legs]
    robots = join_by_robot(data.dirs) + data.unlabelled
    return ModelCard(
        name=config.name,
        model=ModelSpec(config.model, model.config),
        robots=tuple(data.robots),
        signals=tuple(config.signals),
        window=config.window_length,
        morphology=first.layout.morphology,
        encoding_version=ENCODING_VERSION,
        control_dt=_control_dt([p["train"] for p in robots]),
        bounds=data.bounds or None,
        normalization=folded_normalization(model, data.scales) if data.scales else None,
        dataset=DatasetRecord(
            config.data,
            tuple(_dataset_command(d["train"]) for d in data.dirs),
            **dataset_summary([part for d in data.dirs for part in d.values()]),
        ),
        training=record,
        metrics=metrics,
        temperature=temperature,  # fitted on the validation split; heads divide their logits by it
        calibration={
            "fitted_on": "val",
            **calibration_errors(test_logits, torch.from_numpy(test_states), temperature, legs),
        },
    )


def folded_normalization(
    model: nn.Module, scales: dict[str, dict[str, list[float]]]
) -> dict[str, dict[str, list[float]]]:
    """Per robot, the mean and std that give ``model`` its raw windows, the robot's ``scales`` folded in.

    ``model`` trained on windows normalized by each robot's ``scales`` and then by its own buffers; set
    to a robot's result (:func:`~pi_gym.contact.head.set_normalization`) it takes that robot's raw windows.
    """
    mean, std = (getattr(model, k).double().numpy() for k in ("mean", "std"))
    return {
        robot: {
            "mean": (np.asarray(s["mean"]) + np.asarray(s["std"]) * mean).tolist(),
            "std": (np.asarray(s["std"]) * std).tolist(),
        }
        for robot, s in scales.items()
    }


def dataset_summary(datasets: Sequence[RolloutDataset]) -> dict[str, tuple[str, ...]]:
    """The controllers and behaviours of the datasets' episodes, for a card (``walk`` where unrecorded)."""
    return {
        "controllers": tuple(sorted({d.meta.controller for d in datasets})),
        "behaviours": tuple(sorted({e.attrs.get("behaviour", "walk") for d in datasets for e in d.episodes})),
    }


def _control_dt(datasets: Sequence[RolloutDataset]) -> float | dict[str, float]:
    """Seconds per step of the training data (as their shards record it).

    One rate for all robots, or each robot's by its name (``datasets`` hold one robot each, as
    :func:`~pi_gym.contact.windows.join_by_robot` gives them) where the robots were sampled at different
    rates, e.g. each at its Froude time; :data:`~pi_gym.timing.DEFAULT_CONTROL_DT` where no shard records
    one, the rate a card without one stands for.
    """
    rates = {d.robot: round(float(d.meta.dt), 9) for d in datasets if math.isfinite(d.meta.dt)}
    return rates if len(set(rates.values())) > 1 else next(iter(rates.values()), DEFAULT_CONTROL_DT)


def _dataset_command(dataset: RolloutDataset) -> str | None:
    """The ``pi-gym collect`` command that wrote a dataset, rebuilt from the settings its shards record.

    None for data pi-gym did not collect (e.g. imported ``.mat`` files).
    """
    config = dataset.meta.collection
    if config is None:
        return None
    settings = config.get("controller_settings") or {}
    behaviours = list(config.get("behaviours", ["walk"]))
    rate = config.get("control_dt", DEFAULT_CONTROL_DT)
    return (
        f"pi-gym collect --robot {config['robot']} --terrain {','.join(config['terrains'])} "
        f"--gait {','.join(config['gaits'])} --friction {','.join(map(str, config['frictions']))} "
        f"--controller {config.get('controller', 'reference')} "
        + (f"--controller-settings '{json.dumps(settings)}' " if settings else "")
        + (f"--behaviour {','.join(behaviours)} " if behaviours != ["walk"] else "")
        + f"--seconds {config['seconds']:g} "
        + (f"--control-dt {rate:g} " if rate != DEFAULT_CONTROL_DT else "")
        + f"--samples {config['samples']} --seed {config['seed']} --out {config['out']}"
        + ("" if dataset.meta.source == "pi-gym collect" else f"  # then: {dataset.meta.source}")
    )
