"""What a contact-classifier training run is: the recipe a user sets, and the research knobs kept apart.

:class:`TrainConfig` is the paper's recipe: cross-entropy over the 16 contact states, AdamW (lr 1e-4),
batch 64, ReduceLROnPlateau on the validation loss (factor 0.2, patience 3), the checkpoint with the best
validation loss kept, on datasets split by episode (so no window is in two splits; the split depends only on
the data, the gait filter and the split seed, so models trained on different friction subsets of one
dataset share its test episodes) or, to measure what a random split of windows leaks, by window.
:class:`AdaptationConfig`, its ``adaptation``, holds the knobs of the cross-robot study
(:mod:`pi_gym.contact.adaptation`); its defaults leave the recipe as it is. Both are plain frozen
dataclasses: ``pi-gym train-contact`` has one option per field, and a model's card records them
(:class:`~pi_gym.contact.card.TrainingRecord`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import MISSING, dataclass, field, fields, replace
from os import PathLike
from pathlib import Path
from typing import Any

from ..arguments import check_keywords
from ..signals import DEFAULT_SIGNALS
from .models import MODELS

READINGS = ("noisy", "clean")
"""The readings of a dataset's signals a model can train on (:attr:`TrainConfig.readings`): as collected,
with sensor noise, or without (:meth:`~pi_gym.datasets.RolloutDataset.reading`)."""

NORMALIZATIONS = ("pooled", "per_robot")
"""How a raw-window model's features are normalized (:attr:`TrainConfig.normalize`)."""

SPLIT_UNITS = ("episode", "window")
"""What a run's data is split by (:attr:`TrainConfig.split_by`)."""

RENAMED_SETTINGS = {"versions": "readings", "standardise": "normalize"}
"""Settings renamed since runs recorded them, old name -> new. Cards written before read under the new
names (:func:`~pi_gym.contact.card.upgraded`), and ``pi-gym train-contact`` takes the old options, with a
warning, so that the commands those cards record still run."""


@dataclass(frozen=True)
class AdaptationConfig:
    """The research knobs of a training run: label-free adaptation to a new robot, and three refinements.

    A head of robots whose contacts were recorded needs none of them (the defaults change nothing). The
    first five adapt a model to a robot whose contacts are not known, from a teacher's labels
    (:mod:`pi_gym.contact.adaptation`, ``benchmarks/cross_robot.py --adapt``); the last three refine which
    windows are taken and which weights are kept, as the cross-robot study tuned them (``quadrupeds-mlp``
    uses them: ``--jitter 0 --reset-weight 4 --average-last 4``).

    Args:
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
        jitter: Seed of random window offsets within each stride, in all three splits
            (:meth:`~pi_gym.datasets.RolloutDataset.jittered`), so that strided windows see every phase of a
            periodic gait whose period divides the stride; None: windows exactly every stride steps.
        reset_weight: Take each of the ``reset_steps`` windows this many times in the training and validation
            sets of ``data`` (the test set once), to keep their share where a small stride takes many more
            strided windows of every episode.
        average_last: Keep the mean of the last this many epochs' weights (stochastic weight averaging)
            instead of the weights of the best validation loss (default 0: the best). On a robot known only
            by a teacher's labels a student's accuracy can swing by points from one epoch to the next
            where its validation loss does not (docs/results.md); the mean smooths the swing.

    Example:
        >>> AdaptationConfig(lead=10, unlabelled=("data/new",), teacher="runs/teacher").teacher
        ('runs/teacher',)
    """

    lead: int = 0
    unlabelled: tuple[str, ...] = ()
    teacher: tuple[str, ...] = ()
    unlabelled_stride: int | None = None
    teacher_confidence: float = 0.0
    jitter: int | None = None
    reset_weight: int = 1
    average_last: int = 0

    def __post_init__(self) -> None:
        teacher = () if self.teacher is None else self.teacher
        teacher = (teacher,) if isinstance(teacher, (str, PathLike)) else teacher  # one directory
        object.__setattr__(self, "teacher", tuple(map(str, teacher)))
        object.__setattr__(self, "unlabelled", tuple(map(str, self.unlabelled)))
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
        if self.jitter is not None and self.jitter < 0:
            raise ValueError(f"jitter is a seed >= 0 (or None: no jitter), got {self.jitter}")
        if self.reset_weight < 1:
            raise ValueError(
                f"reset_weight takes each reset window that many times, >= 1; got {self.reset_weight}"
            )
        if self.average_last < 0:
            raise ValueError(
                f"average_last counts the last epochs whose weights are averaged, >= 0; got "
                f"{self.average_last}"
            )


@dataclass(frozen=True)
class TrainConfig:
    """A contact-classifier training run: the recipe, and its research knobs in ``adaptation``.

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
        split: Train, validation and test fractions of the episodes (of the windows, split by window).
        split_seed: Seed of the split.
        split_by: ``episode`` (no episode is in two splits) or ``window``: the windows ending at every
            step of all episodes are pooled and split at random (seeded by ``split_seed``), so a test
            window's neighbours, nearly the same windows, are in training: to measure that leak, not to
            score a model. A run takes, of its split's windows, those at its ``first`` and ``stride``;
            unlabelled robots need ``episode``.
        first: Step of each episode at which the first window ends (default ``window - 1``); the same value
            for every model gives every model the same labelled samples.
        stride: Steps between consecutive windows of the training and validation sets.
        data_strides: ``stride`` per directory of ``data``, in its order (default: ``stride`` for every
            one), to weigh a mix: e.g. a large walking dataset taken sparsely beside small behaviour mixes.
        reset_steps: Also take the windows ending at each of the first ``reset_steps`` steps of every
            episode (all three splits), whatever ``first`` and ``stride``: the windows right after a reset,
            padded with the first sample as an env wrapper pads them, so that a head is right from an
            episode's first step (``window`` covers every padded one).
        readings: Which readings of the signals train and validate: ``noisy`` (as collected, with sensor
            noise), ``clean`` (the shards' noise-free signals) or both, each window once per reading, so
            that a head also holds on envs without noise (pi-gym's envs have none unless asked); the test
            split stays noisy.
        eval_stride: Steps between consecutive windows of the test set (default 1: every step; strided windows
            can fall at one phase of a periodic gait and overstate the accuracy). A card written before this
            default recorded ``null`` for the test set at ``stride``, and reads so
            (:func:`~pi_gym.contact.card.upgraded`).
        normalize: How a raw-window model with a mean and std (``mlp``) scales its features: ``pooled``,
            by the mean and std of all training windows, or ``per_robot``, each robot's windows by their
            own (of its train episodes, ``unlabelled`` robots' included), as a PI model's bounds are per
            robot. The card keeps a per-robot model's statistics by robot (``normalization``); a head of
            it is made for one of them (:class:`~pi_gym.contact.ContactHead`'s ``robot``).
        epochs, batch_size, lr, weight_decay, patience, factor: The optimisation recipe.
        seed: Seed of initialisation, shuffling and dropout.
        name: Name recorded in the model card.
        adaptation: The research knobs (:class:`AdaptationConfig`); the default changes nothing.

    Example:
        >>> config = TrainConfig(("data/b2",), model="mlp", adaptation=AdaptationConfig(average_last=4))
        >>> config.window_length, config.adaptation.average_last
        (10, 4)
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
    split_by: str = "episode"
    first: int | None = None
    stride: int = 1
    data_strides: tuple[int, ...] | None = None
    reset_steps: int = 0
    readings: tuple[str, ...] = ("noisy",)
    eval_stride: int = 1
    normalize: str = "pooled"
    epochs: int = 40
    batch_size: int = 64
    lr: float = 1e-4
    weight_decay: float = 1e-2
    patience: int = 3
    factor: float = 0.2
    seed: int = 0
    name: str = "contact"
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", tuple(map(str, self.data)))
        if not self.data:
            raise ValueError("give at least one dataset directory")
        if not self.readings or set(self.readings) - set(READINGS):
            raise ValueError(f"readings must be some of {READINGS}, got {self.readings}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {list(MODELS)}, got {self.model!r}")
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
        if self.eval_stride is None or self.eval_stride < 1:
            raise ValueError(
                f"eval_stride is the steps between test windows, >= 1 (default 1: every step; to score at "
                f"the training stride, give that stride); got {self.eval_stride}"
            )
        if self.split_by not in SPLIT_UNITS:
            raise ValueError(f"split_by must be one of {SPLIT_UNITS}, got {self.split_by!r}")
        if self.split_by == "window" and self.adaptation.unlabelled:
            raise ValueError(
                f"split_by='window' splits labelled data only; unlabelled {self.adaptation.unlabelled} need "
                "split_by='episode'"
            )
        if self.normalize not in NORMALIZATIONS:
            raise ValueError(f"normalize must be one of {NORMALIZATIONS}, got {self.normalize!r}")
        if self.normalize == "per_robot" and not hasattr(MODELS[self.model], "normalize"):
            raise ValueError(
                f"normalize='per_robot' scales the features of a raw-window model with a mean and std "
                f"(mlp); {self.model!r} has none (a PI model's bounds are per robot already)"
            )
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ValueError(
                "epochs and batch_size must be >= 1 and lr > 0, got "
                f"{self.epochs}, {self.batch_size}, {self.lr}"
            )
        if self.adaptation.reset_weight > 1 and not self.reset_steps:
            raise ValueError(
                f"reset_weight > 1 takes the reset windows again, so it needs reset_steps; got "
                f"reset_weight={self.adaptation.reset_weight}, reset_steps={self.reset_steps}"
            )
        if self.adaptation.average_last > self.epochs:
            raise ValueError(
                f"average_last counts the last epochs whose weights are averaged, 0 to epochs "
                f"({self.epochs}); got {self.adaptation.average_last}"
            )

    @property
    def window_length(self) -> int:
        """The window length in use."""
        return self.window or MODELS[self.model].default_window

    def adapted(self, **knobs: Any) -> TrainConfig:
        """This run with the :class:`AdaptationConfig` fields ``knobs`` changed.

        Example:
            >>> TrainConfig(("data/go1",)).adapted(lead=10).adaptation.lead
            10
        """
        return replace(self, adaptation=replace(self.adaptation, **knobs))


def settings(config: TrainConfig) -> Iterator[tuple[str, Any, Any]]:
    """Every setting of ``config`` as ``(name, value, default)``: the recipe's, then its adaptation's.

    The settings are the fields of :class:`TrainConfig` but ``adaptation`` and those of
    :class:`AdaptationConfig`, which share one namespace (a card's ``training`` record and the options of
    ``pi-gym train-contact`` hold them side by side); ``data`` has no default (``None`` here).

    Example:
        >>> [name for name, value, default in settings(TrainConfig(("d",))) if value != default]
        ['data']
    """
    for owner in (config, config.adaptation):
        for f in fields(owner):
            if f.name != "adaptation":
                yield f.name, getattr(owner, f.name), None if f.default is MISSING else f.default


def train_command(config: TrainConfig, out: str | Path, threads: int = 0) -> str:
    """The ``pi-gym train-contact`` command that runs ``config``: the settings that differ from the defaults.

    Example:
        >>> train_command(TrainConfig(("data/b2",), model="light_cnn", data_strides=(30,)), "runs/b2", 1)
        'pi-gym train-contact --data data/b2 --model light_cnn --data-strides 30 --threads 1 --out runs/b2'
    """
    flags, words = {"gaits": "--gait", "frictions": "--friction"}, ["pi-gym train-contact"]
    for name, value, default in settings(config):
        if value == default:
            continue
        if isinstance(value, dict):
            text = f"'{json.dumps(value)}'"
        else:
            text = ",".join(map(str, value)) if isinstance(value, tuple) else str(value)
        words.append(f"{flags.get(name, '--' + name.replace('_', '-'))} {text}")
    return " ".join([*words, *([f"--threads {threads}"] if threads else []), f"--out {out}"])
