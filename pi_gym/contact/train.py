"""Train and evaluate contact classifiers the paper's way, on rollout datasets written by ``pi-gym collect``.

The recipe: cross-entropy over the 16 contact states, AdamW (lr 1e-4), batch 64, ReduceLROnPlateau on the
validation loss (factor 0.2, patience 3), the checkpoint with the best validation loss kept. Datasets are
split by episode, so no window is in two splits; the split depends only on the data, the gait filter and the
split seed, so models trained on different friction subsets of one dataset share its test episodes.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn
from tqdm.auto import tqdm

from ..arguments import check_keywords
from ..bounds import Bounds, percentile_bounds
from ..datasets import RolloutDataset
from ..datasets.collect import DEFAULT_CONTROL_DT
from ..encoding import ENCODING_VERSION
from ..signals import DEFAULT_SIGNALS
from .calibration import calibration_errors, fit_temperature
from .head import load_model, save_model, set_standardisation
from .inputs import ModelInput, model_inputs
from .metrics import contact_metrics
from .models import MODELS, batched_logits, get_model

SIGNAL_VERSIONS = ("noisy", "clean")
"""The versions of a dataset's signals a model can train on (:attr:`TrainConfig.versions`)."""

STANDARDISATIONS = ("pooled", "per_robot")
"""How a raw-window model's features are standardised (:attr:`TrainConfig.standardise`)."""


@dataclass(frozen=True)
class TrainConfig:
    """A contact-classifier training run.

    Args:
        data: Dataset directories (several robots train one model across robots; several directories of one
            robot are split each on its own and joined).
        model: A kind of :data:`~pi_gym.contact.models.MODELS`: ``concat_cnn`` (PIs), ``lin_cnn`` or ``mlp``
            (raw windows).
        model_config: Further arguments of the model's constructor, e.g. ``{"channels": 8}`` for a narrower
            ``light_cnn`` (default: the model's own defaults).
        window: Window length (default: the model's ``default_window``, the paper's 10 steps, Lin et al.'s
            150).
        signals: Signals the model sees.
        gaits: Keep only these gaits (before the split).
        frictions: Train and validate only on these frictions (after the split).
        split: Train, validation and test fractions of the episodes.
        split_seed: Seed of the split by episode.
        first: Step of each episode at which the first window ends (default ``window - 1``); the same value
            for every model gives every model the same labelled samples.
        stride: Steps between consecutive windows of the training and validation sets.
        data_strides: ``stride`` per directory of ``data``, in its order (default: ``stride`` for every
            one), to weigh a mix: e.g. a large walking dataset taken sparsely beside small behaviour mixes.
        reset_steps: Also take the windows ending at each of the first ``reset_steps`` steps of every
            episode (all three splits), whatever ``first`` and ``stride``: the windows right after a reset,
            padded with the first sample as an env wrapper pads them, so that a head is right from an
            episode's first step (``window`` covers every padded one).
        reset_weight: Take each of those reset windows this many times in the training and validation sets
            of ``data`` (the test set once), to keep their share where a small stride takes many more
            strided windows of every episode.
        versions: Which signals train and validate: ``noisy`` (as collected, with sensor noise), ``clean``
            (the shards' noise-free signals) or both, each window once per version, so that a head also
            holds on envs without noise (pi-gym's envs have none unless asked); the test split stays noisy.
        eval_stride: Steps between consecutive windows of the test set (default: ``stride``).
        jitter: Seed of random window offsets within each stride, in all three splits
            (:meth:`~pi_gym.datasets.RolloutDataset.jittered`), so that strided windows see every phase of a
            periodic gait whose period divides the stride; None: windows exactly every stride steps.
        lead: Windows end this many steps after the step whose contacts they are labelled with, so the model
            also sees that many later samples: an offline labeller (a ``teacher``), not a head, since an env
            has no later samples (heads refuse it). With ``unlabelled``, a teacher's labels line up with
            the steps it labels, the windows ending ``lead`` steps later.
        unlabelled: Dataset directories of robots whose contacts are not read, e.g. a new robot's logs.
            Their train and validation episodes join training with the states ``teacher`` predicts for
            them; the teacher reads them with their own PI bounds or, if it takes raw windows, their own
            mean and std. Their test episodes are scored with their true contacts for the card
            (``metrics.test_unlabelled``).
        teacher: Saved models that label ``unlabelled``, typically of ``lead`` > 0 trained on ``data``;
            several vote: each window gets the state of their mean probabilities (a vote of teachers
            trained with other seeds, ``benchmarks/cross_robot.py --teachers``). A model of ``lead`` > 0
            trained beside a teacher's labels is a teacher again, one that has read the new robot: it labels
            it for the next round (``benchmarks/cross_robot.py --rounds``). One directory may be given as a
            string.
        unlabelled_stride: Steps between consecutive windows of ``unlabelled`` (default: ``stride``).
        teacher_confidence: Keep only the windows of ``unlabelled`` whose state the teachers give a mean
            probability of at least this (default 0: every window they label).
        standardise: How a raw-window model with a mean and std (``mlp``) scales its features: ``pooled``,
            by the mean and std of all training windows, or ``per_robot``, each robot's windows by their
            own (of its train episodes, ``unlabelled`` robots' included), as a PI model's bounds are per
            robot. The card keeps a per-robot model's statistics by robot (``standardisation``); a head of
            it is made for one of them (:class:`~pi_gym.contact.ContactHead`'s ``robot``).
        average_last: Keep the mean of the last this many epochs' weights (stochastic weight averaging)
            instead of the weights of the best validation loss (default 0: the best). On a robot known only
            by a teacher's labels a student's accuracy can swing by points from one epoch to the next
            where its validation loss does not (docs/results.md); the mean smooths the swing.
        epochs, batch_size, lr, weight_decay, patience, factor: The optimisation recipe.
        seed: Seed of initialisation, shuffling and dropout.
        name: Name recorded in the model card.
    """

    data: tuple[str, ...]
    model: str = "concat_cnn"
    model_config: dict[str, Any] | None = None
    window: int | None = None
    signals: tuple[str, ...] = DEFAULT_SIGNALS
    gaits: tuple[str, ...] | None = None
    frictions: tuple[float, ...] | None = None
    split: tuple[float, float, float] = (0.7, 0.15, 0.15)
    split_seed: int = 0
    first: int | None = None
    stride: int = 1
    data_strides: tuple[int, ...] | None = None
    reset_steps: int = 0
    reset_weight: int = 1
    versions: tuple[str, ...] = ("noisy",)
    eval_stride: int | None = None
    jitter: int | None = None
    lead: int = 0
    unlabelled: tuple[str, ...] = ()
    teacher: tuple[str, ...] = ()
    unlabelled_stride: int | None = None
    teacher_confidence: float = 0.0
    standardise: str = "pooled"
    average_last: int = 0
    epochs: int = 40
    batch_size: int = 64
    lr: float = 1e-4
    weight_decay: float = 1e-2
    patience: int = 3
    factor: float = 0.2
    seed: int = 0
    name: str = "contact"

    def __post_init__(self) -> None:
        if self.teacher is None or isinstance(self.teacher, (str, PathLike)):  # none, or one
            object.__setattr__(self, "teacher", () if self.teacher is None else (str(self.teacher),))
        if self.reset_weight < 1 or (self.reset_weight > 1 and not self.reset_steps):
            raise ValueError(
                f"reset_weight takes each reset window that many times, >= 1, and > 1 only with reset_steps; "
                f"got reset_weight={self.reset_weight}, reset_steps={self.reset_steps}"
            )
        if self.jitter is not None and self.jitter < 0:
            raise ValueError(f"jitter is a seed >= 0 (or None: no jitter), got {self.jitter}")
        if not self.versions or set(self.versions) - set(SIGNAL_VERSIONS):
            raise ValueError(f"versions must be some of {SIGNAL_VERSIONS}, got {self.versions}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {list(MODELS)}, got {self.model!r}")
        if not self.data:
            raise ValueError("give at least one dataset directory")
        if self.model_config:  # the input sizes come from the data
            check_keywords(
                MODELS[self.model], self.model_config, what=f"model_config of {self.model}", positional=2
            )
        if self.data_strides is not None and (
            len(self.data_strides) != len(self.data) or min(self.data_strides) < 1
        ):
            raise ValueError(
                f"data_strides must be one stride >= 1 per data directory ({len(self.data)}), got "
                f"{self.data_strides}"
            )
        if self.lead < 0:
            raise ValueError(
                f"lead is the steps a window ends after its labelled step, >= 0; got {self.lead}"
            )
        if bool(self.unlabelled) != bool(self.teacher):
            raise ValueError(
                f"unlabelled data needs a teacher to label it and a teacher needs unlabelled data; got "
                f"unlabelled={self.unlabelled}, teacher={self.teacher!r}"
            )
        if not 0 <= self.teacher_confidence < 1:
            raise ValueError(
                f"teacher_confidence is a probability the teachers' state must reach, in [0, 1); got "
                f"{self.teacher_confidence}"
            )
        if self.standardise not in STANDARDISATIONS:
            raise ValueError(f"standardise must be one of {STANDARDISATIONS}, got {self.standardise!r}")
        if self.standardise == "per_robot" and not hasattr(MODELS[self.model], "standardise"):
            raise ValueError(
                f"standardise='per_robot' scales the features of a raw-window model with a mean and std "
                f"(mlp); {self.model!r} has none (a PI model's bounds are per robot already)"
            )
        if not 0 <= self.average_last <= self.epochs:
            raise ValueError(
                f"average_last counts the last epochs whose weights are averaged, 0 to epochs "
                f"({self.epochs}); got {self.average_last}"
            )
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ValueError(
                "epochs and batch_size must be >= 1 and lr > 0, got "
                f"{self.epochs}, {self.batch_size}, {self.lr}"
            )

    @property
    def window_length(self) -> int:
        """The window length in use."""
        return self.window or MODELS[self.model].default_window


def load_dataset(
    path: str | Path,
    window: int,
    signals: Sequence[str],
    gaits: Sequence[str] | None = None,
    jitter: int | None = None,
) -> RolloutDataset:
    """The episodes of one dataset directory, of ``gaits`` only if given, windows ``jitter``-ed if given."""
    dataset = RolloutDataset(path, window, signals).jittered(jitter)
    if not gaits:
        return dataset
    try:
        return dataset.filter(gait=tuple(gaits))
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


def load_splits(
    path: str | Path,
    window: int,
    signals: Sequence[str],
    gaits: Sequence[str] | None,
    split: Sequence[float],
    split_seed: int,
    jitter: int | None = None,
) -> dict[str, RolloutDataset]:
    """``{"train", "val", "test"}`` parts of one directory, split by episode; as :func:`load_dataset`."""
    parts = load_dataset(path, window, signals, gaits, jitter).split(split, seed=split_seed)
    return dict(zip(("train", "val", "test"), parts, strict=True))


def keep_frictions(dataset: RolloutDataset, frictions: Sequence[float] | None) -> RolloutDataset:
    """The episodes of ``dataset`` on one of ``frictions`` (all if None)."""
    return dataset.filter(friction=tuple(float(f) for f in frictions)) if frictions else dataset


def dataset_bounds(dataset: RolloutDataset, stride: int = 10) -> Bounds:
    """Percentile bounds of a dataset's signals (every ``stride``-th step), as a head trained on it uses."""
    bounds = percentile_bounds(dataset.samples(stride=stride)[0], dataset.layout)
    bounds.meta["robot"] = dataset.robot
    return bounds


def dataset_standardisation(dataset: RolloutDataset, stride: int = 10) -> dict[str, list[float]]:
    """Mean and std of a dataset's features (every ``stride``-th step), as a per-robot raw-window model uses.

    Example:
        >>> scale = dataset_standardisation(RolloutDataset("data/b2", 10))  # doctest: +SKIP
        >>> len(scale["mean"]) == len(scale["std"])  # doctest: +SKIP
        True
    """
    x = dataset.samples(stride=stride)[0]
    return {"mean": x.mean(0).tolist(), "std": np.maximum(x.std(0), 1e-6).tolist()}


def standardised(x: NDArray, scale: dict[str, list[float]] | None) -> NDArray:
    """Raw windows ``(N, w, D)`` standardised by ``scale`` (:func:`dataset_standardisation`), or as given."""
    if scale is None:
        return x
    return ((x - np.asarray(scale["mean"])) / np.asarray(scale["std"])).astype(np.float32)


def predict_logits(model: nn.Module, x: torch.Tensor, batch_size: int = 1024) -> torch.Tensor:
    """Logits of ``x`` in evaluation mode, in batches."""
    model.eval()
    return batched_logits(model, x, batch_size)


def fit(
    model: nn.Module,
    train: tuple[torch.Tensor, torch.Tensor],
    val: tuple[torch.Tensor, torch.Tensor],
    config: TrainConfig,
    out: Path | None = None,
    progress: bool = True,
) -> list[dict[str, float]]:
    """Train ``model`` in place with the paper's recipe; keep the weights of the best validation loss.

    With ``config.average_last``, keep the mean of the last epochs' weights instead.

    Writes ``metrics.csv`` (one row per epoch) and TensorBoard logs under ``out`` when given.
    Returns the per-epoch history.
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
        if epoch > config.epochs - config.average_last:  # the last epochs' weights, summed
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
        best_state = {
            k: v / config.average_last if v.is_floating_point() else last[k] for k, v in summed.items()
        }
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
) -> dict[str, Any]:
    """Train one model on ``config.data``, evaluate it on the test split, save it with its card in ``out``.

    Returns the card (whose ``metrics`` hold the test metrics).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    w, model_class = config.window_length, get_model(config.model)
    uses_pis = model_class.input_kind is ModelInput.PI_TILES
    splitting = (config.signals, config.gaits, config.split, config.split_seed, config.jitter)
    dirs, unlabelled = (
        [load_splits(p, w, *splitting) for p in paths] for paths in (config.data, config.unlabelled)
    )
    parts, new_parts = join_by_robot(dirs), join_by_robot(unlabelled)
    robots, new_robots = ([p["train"].robot for p in ps] for ps in (parts, new_parts))
    if set(robots) & set(new_robots):
        raise ValueError(
            f"robots {sorted(set(robots) & set(new_robots))} are in both data and unlabelled: a robot's "
            "contacts are used or not"
        )
    bounds = {  # PI models only: a model of raw windows or forces encodes nothing
        p["train"].robot: dataset_bounds(keep_frictions(p["train"], config.frictions))
        for p in (parts + new_parts if uses_pis else [])
    }
    scales = {  # per-robot raw-window models only
        p["train"].robot: dataset_standardisation(keep_frictions(p["train"], config.frictions))
        for p in (parts + new_parts if config.standardise == "per_robot" else [])
    }
    torch.manual_seed(config.seed)

    def windows(
        datasets: Sequence[tuple[RolloutDataset, int]], lead: int = 0, reset_weight: int = 1
    ) -> tuple[NDArray, NDArray]:
        """Model inputs and true contact states of ``(dataset, stride)`` pairs, concatenated.

        ``reset_weight - 1`` more copies of each dataset's reset windows follow its windows.
        """
        xs, ys = [], []
        for d, stride in datasets:
            x, y = model_inputs(kind, d, bounds.get(d.robot), first, stride, config.reset_steps, lead)
            if reset_weight > 1:  # the reset windows alone: the strided ones would start past every episode
                x0, y0 = model_inputs(kind, d, bounds.get(d.robot), 2**62, 1, config.reset_steps, lead)
                x, y = (
                    np.concatenate([x, *[x0] * (reset_weight - 1)]),
                    np.concatenate([y, *[y0] * (reset_weight - 1)]),
                )
            xs.append(standardised(x, scales.get(d.robot)))
            ys.append(y)
        return np.concatenate(xs), np.concatenate(ys)

    def inputs(
        part: str, frictions: Sequence[float] | None, strides: Sequence[int], clean: Sequence[bool] = (False,)
    ) -> tuple[torch.Tensor, torch.Tensor]:
        pairs = [
            (keep_frictions(d[part], frictions).reading(clean=c), stride)
            for robot in robots
            for d, stride in zip(dirs, strides, strict=True)
            if d[part].robot == robot
            for c in clean
        ]
        x, y = windows(pairs, config.lead, config.reset_weight if part != "test" else 1)
        if part != "test" and unlabelled:
            x2, y2 = zip(*(teacher_labelled(d[part], clean) for d in unlabelled), strict=True)
            x, y = np.concatenate([x, *x2]), np.concatenate([y, *y2])
        return torch.from_numpy(x), torch.from_numpy(y)

    def teacher_labelled(dataset: RolloutDataset, clean: Sequence[bool]) -> tuple[NDArray, NDArray]:
        """Windows of unlabelled data and the teacher's states for them (read from the noisy signals)."""
        dataset, stride = keep_frictions(dataset, config.frictions), config.unlabelled_stride or config.stride
        states, labelled = teacher_states(
            config.teacher,
            dataset,
            first,
            stride,
            config.reset_steps,
            log,
            config.lead,
            config.teacher_confidence,
        )
        x, _ = windows([(dataset.reading(clean=c), stride) for c in clean], config.lead)
        return x[np.tile(labelled, len(clean))], np.tile(states, len(clean))

    start = time.perf_counter()
    first, kind = config.first, model_class.input_kind
    versions = [v == "clean" for v in config.versions]
    strides = config.data_strides or (config.stride,) * len(dirs)
    train, val = (
        inputs("train", config.frictions, strides, versions),
        inputs("val", config.frictions, strides, versions),
    )
    test = inputs("test", None, (config.eval_stride or config.stride,) * len(dirs))
    log(
        f"{config.model}: {len(train[1])} training, {len(val[1])} validation, {len(test[1])} test windows "
        f"({time.perf_counter() - start:.0f} s to build)"
    )
    model = model_class.for_inputs(train[0], w, **(config.model_config or {}))
    start = time.perf_counter()
    history = fit(model, train, val, config, out, progress)
    seconds = time.perf_counter() - start
    test_logits = predict_logits(model, test[0])
    temperature = fit_temperature(predict_logits(model, val[0]), val[1])
    metrics = {"test": contact_metrics(test_logits.argmax(1).numpy(), test[1].numpy())}
    if unlabelled:  # scored with the true contacts, which training never read
        x, y = windows([(d["test"], config.eval_stride or config.stride) for d in unlabelled], config.lead)
        predicted = predict_logits(model, torch.from_numpy(x)).argmax(1).numpy()
        metrics["test_unlabelled"] = contact_metrics(predicted, y)
    legs = [leg.name for leg in parts[0]["train"].layout.morphology.legs]
    card = {
        "name": config.name,
        "model": {"kind": config.model, "config": model.config},
        "robots": robots + new_robots,
        "signals": list(config.signals),
        "window": w,
        **parts[0]["train"].layout.morphology.to_dict(),  # base, grid, legs: what Morphology.from_dict reads
        "encoding_version": ENCODING_VERSION,
        "control_dt": _control_dt([p["train"] for p in parts + new_parts]),
        "bounds": {robot: b.to_dict() for robot, b in bounds.items()} if uses_pis else None,
        "standardisation": folded_standardisation(model, scales) if scales else None,
        "dataset": {
            "dirs": [str(p) for p in config.data],
            "commands": [_dataset_command(d["train"]) for d in dirs],
            **dataset_summary([part for d in dirs for part in d.values()]),
        },
        "training": {
            **asdict(replace(config, data=tuple(str(p) for p in config.data))),
            "train_windows": len(train[1]),
            "val_windows": len(val[1]),
            "seconds": round(seconds, 1),
            "epochs_run": len(history),
            "best_val_loss": min(h["val_loss"] for h in history),
            "torch_threads": torch.get_num_threads(),
            "command": train_command(config, out, torch.get_num_threads()),
        },
        "metrics": metrics,
        "temperature": temperature,  # fitted on the validation split; heads divide their logits by it
        "calibration": {"fitted_on": "val", **calibration_errors(test_logits, test[1], temperature, legs)},
    }
    if scales:  # saved as the first robot's model
        set_standardisation(model, card["standardisation"][robots[0]])
    save_model(model, card, out)
    for split, m in metrics.items():
        log(f"{split}: state accuracy {m['state_accuracy']:.4f}, foot F1 {m['foot_f1_mean']:.4f}")
    return card


def folded_standardisation(
    model: nn.Module, scales: dict[str, dict[str, list[float]]]
) -> dict[str, dict[str, list[float]]]:
    """Per robot, the mean and std that give ``model`` its raw windows, the robot's ``scales`` folded in.

    ``model`` trained on windows standardised by each robot's ``scales`` and then by its own buffers; set
    to a robot's result (:func:`~pi_gym.contact.head.set_standardisation`) it takes that robot's raw windows.
    """
    mean, std = (getattr(model, k).double().numpy() for k in ("mean", "std"))
    return {
        robot: {
            "mean": (np.asarray(s["mean"]) + np.asarray(s["std"]) * mean).tolist(),
            "std": (np.asarray(s["std"]) * std).tolist(),
        }
        for robot, s in scales.items()
    }


def train_command(config: TrainConfig, out: str | Path, threads: int = 0) -> str:
    """The ``pi-gym train-contact`` command that runs ``config``: the settings that differ from the defaults.

    Example:
        >>> train_command(TrainConfig(("data/b2",), model="light_cnn", data_strides=(30,)), "runs/b2", 1)
        'pi-gym train-contact --data data/b2 --model light_cnn --data-strides 30 --threads 1 --out runs/b2'
    """
    flags, words = {"gaits": "--gait", "frictions": "--friction"}, ["pi-gym train-contact"]
    for field in fields(TrainConfig):
        value = getattr(config, field.name)
        if value == field.default:
            continue
        if isinstance(value, dict):
            text = f"'{json.dumps(value)}'"
        else:
            text = ",".join(map(str, value)) if isinstance(value, tuple) else str(value)
        words.append(f"{flags.get(field.name, '--' + field.name.replace('_', '-'))} {text}")
    return " ".join([*words, *([f"--threads {threads}"] if threads else []), f"--out {out}"])


def join_by_robot(splits: Sequence[dict[str, RolloutDataset]]) -> list[dict[str, RolloutDataset]]:
    """The splits of several dataset directories, those of one robot joined part by part, in robot order."""
    joined: dict[str, dict[str, RolloutDataset]] = {}
    for parts in splits:
        robot = parts["train"].robot
        if robot in joined:
            joined[robot] = {k: joined[robot][k].join(v) for k, v in parts.items()}
        else:
            joined[robot] = dict(parts)
    return list(joined.values())


def dataset_summary(datasets: Sequence[RolloutDataset]) -> dict[str, list[str]]:
    """The controllers and behaviours of the datasets' episodes, for a card (``walk`` where unrecorded)."""
    return {
        "controllers": sorted({d.meta.controller for d in datasets}),
        "behaviours": sorted({e.attrs.get("behaviour", "walk") for d in datasets for e in d.episodes}),
    }


def _control_dt(datasets: Sequence[RolloutDataset]) -> float | dict[str, float] | None:
    """Seconds per step of the training data (as their shards record it), None where unknown.

    One rate for all robots, or each robot's by its name (``datasets`` hold one robot each, as
    :func:`join_by_robot` gives them) where the robots were sampled at different rates, e.g. each at its
    Froude time.
    """
    rates = {d.robot: round(float(d.meta.dt), 9) for d in datasets if math.isfinite(d.meta.dt)}
    return rates if len(set(rates.values())) > 1 else next(iter(rates.values()), None)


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
        split: ``"all"`` episodes, or the ``"train"``, ``"val"`` or ``"test"`` part of the split the model was
            trained with (same fractions, seed and gait filter).
        frictions: Keep only episodes on these frictions.
        gaits: Keep only these gaits (default: the model's training gaits).
        log: Where messages go.
        bounds: The bounds a PI model encodes with (default: its card's for the dataset's robot; for a robot
            it was not trained on, percentile bounds of the evaluated signals themselves, a calibration
            without labels, which is logged).
        stride: Score every ``stride``-th step of each episode (1: every step); by default the card's
            evaluation stride, as the model was scored when it was trained.

    A raw-window model reads the dataset's robot with its card's statistics for it: pooled, as it was
    saved, or, standardised per robot, the robot's own; a robot a per-robot card does not know, with the
    evaluated windows' own mean and std (logged).
    """
    predicted, states, dataset = predict_split(
        name_or_dir, data, split, frictions, gaits, log, bounds, stride
    )
    log(f"scored {len(states)} samples of {len(dataset.episodes)} {split} episodes")
    return contact_metrics(predicted, states)


def predict_split(
    name_or_dir: str | Path,
    data: str | Path,
    split: str = "test",
    frictions: Sequence[float] | None = None,
    gaits: Sequence[str] | None = None,
    log: Callable[[str], None] = print,
    bounds: Bounds | None = None,
    stride: int | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64], RolloutDataset]:
    """What :func:`evaluate_model` scores: the predicted and true contact states of the windows it takes.

    Arguments as :func:`evaluate_model`'s. The windows end at the card's ``first`` step of each episode of the
    returned dataset (in its order), every ``stride`` steps (by default the card's ``eval_stride``).

    Example:
        >>> predicted, states, test = predict_split("runs/b2", "data/b2")  # doctest: +SKIP
        >>> (predicted != states).mean()  # doctest: +SKIP
    """
    model, card = load_model(name_or_dir)
    x, states, dataset = split_inputs(model, card, data, split, frictions, gaits, log, bounds, stride)
    return predict_logits(model, torch.from_numpy(x)).argmax(1).numpy(), states, dataset


def split_inputs(
    model: nn.Module,
    card: dict[str, Any],
    data: str | Path,
    split: str = "test",
    frictions: Sequence[float] | None = None,
    gaits: Sequence[str] | None = None,
    log: Callable[[str], None] = print,
    bounds: Bounds | None = None,
    stride: int | None = None,
) -> tuple[NDArray, NDArray[np.int64], RolloutDataset]:
    """The inputs and true states of the windows :func:`predict_split` scores, for a loaded model and card.

    For evaluations that change the model first (e.g. a raw-window model standardised with the evaluated
    robot's own statistics); the other arguments as :func:`evaluate_model`'s.
    """
    kind, training = model.input_kind, card["training"]
    if split not in ("all", "train", "val", "test"):
        raise ValueError(f"split must be all, train, val or test, got {split!r}")
    if stride is not None and stride < 1:
        raise ValueError(f"stride must be >= 1 (1: every step), got {stride}")
    gaits = gaits or training["gaits"]
    jitter = training.get("jitter")
    if split == "all":
        dataset = load_dataset(data, card["window"], card["signals"], gaits, jitter)
    else:
        parts = load_splits(
            data, card["window"], card["signals"], gaits, training["split"], training["split_seed"], jitter
        )
        dataset = parts[split]
        if not dataset.episodes:
            total = sum(len(p.episodes) for p in parts.values())
            raise ValueError(
                f"{data}: the {split} split ({training['split']} of its episodes by episode) holds none of "
                f"its {total} episodes; score them all with --split all"
            )
    try:
        dataset = keep_frictions(dataset, frictions)
    except ValueError as err:
        raise ValueError(f"{data} ({split} episodes): {err}") from None
    if kind is ModelInput.PI_TILES and bounds is None:
        bounds = card_bounds(card, dataset, log)
    x, states = model_inputs(
        kind,
        dataset,
        bounds,
        training["first"],
        stride or training.get("eval_stride") or training["stride"],
        training.get("reset_steps", 0),
        training.get("lead", 0),
    )
    if card.get("standardisation"):  # each robot by its own statistics (a pooled model: as it was saved)
        robot_standardisation(model, card, dataset.robot, x, log)
    return x, states, dataset


def card_bounds(card: dict[str, Any], dataset: RolloutDataset, log: Callable[[str], None] = print) -> Bounds:
    """A PI model's bounds for ``dataset``'s robot: its card's, or for another robot its own signals'."""
    if dataset.robot in card["bounds"]:
        return Bounds.from_dict(card["bounds"][dataset.robot])
    log(f"{dataset.robot} is not among the model's robots {card['robots']}: bounds from its signals")
    return dataset_bounds(dataset)


def robot_standardisation(
    model: nn.Module, card: dict[str, Any], robot: str, x: NDArray, log: Callable[[str], None] = print
) -> None:
    """Standardise a raw-window model for ``robot``, whose windows ``x`` it is about to read.

    A robot of the card keeps the card's statistics (a per-robot card's for that robot, else the pooled
    ones the model was saved with); a robot the card does not know is standardised by ``x``'s own mean and
    std, a calibration without labels (logged), as :func:`card_bounds` calibrates a PI model. For a
    per-robot card that stands for the robot's statistics followed by the model's own scaling, which the
    card does not keep apart; that scaling is about the identity (it was fitted on windows already
    standardised robot by robot).
    """
    if robot in card["robots"]:
        if card.get("standardisation"):
            set_standardisation(model, card["standardisation"][robot])
        return
    log(f"{robot} is not among the model's robots {card['robots']}: standardised by its signals")
    model.standardise(torch.from_numpy(x))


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
    windows standardised with their own mean and std. No true contact is read. Several teachers vote: a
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
    kind, seeing = model.input_kind, int(card["training"].get("lead", 0))
    seen = dataset.windowed(card["window"], card["signals"])
    bounds = card_bounds(card, seen, log) if kind is ModelInput.PI_TILES else None
    x = model_inputs(kind, seen, bounds, first, stride, reset_steps, seeing)[0]
    if kind is ModelInput.RAW_WINDOWS:
        robot_standardisation(model, card, dataset.robot, x, log)
    steps = [[dataset.labelled_steps(e.steps, first, stride, reset_steps, n) for n in (lead, seeing)]
             for e in dataset.episodes]  # fmt: skip
    labelled = np.concatenate([np.isin(mine, its) for mine, its in steps])
    kept = np.concatenate([np.isin(its, mine) for mine, its in steps])
    logits = predict_logits(model, torch.from_numpy(x[kept])) / card.get("temperature", 1.0)
    return torch.softmax(logits, 1).double().numpy(), labelled
