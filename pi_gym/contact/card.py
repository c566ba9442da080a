"""A saved contact model's card: what the model reads, how it was trained and how well it did.

A model directory holds ``card.json`` beside its weights (:func:`~pi_gym.contact.head.load_model`), read
as a :class:`ModelCard` whose fields are the card's entries. :meth:`ModelCard.from_dict` refuses an entry
it does not know, naming it and the known ones, and a card of another :data:`SCHEMA_VERSION`; it fills the
documented default of an entry that older cards lack. :meth:`ModelCard.to_dict` writes every entry, so
``ModelCard.from_dict(card.to_dict()) == card``.

Cards written before schema version 1 carry no ``schema_version`` and are read as version 1: such cards
(the first heads') lack ``control_dt``, ``temperature``, ``calibration``, ``base`` and ``imu_site``, list
their legs as ``[name, [row, col]]``, and their ``training`` record lacks the settings added since; each
takes its default. Entries renamed since (:data:`RENAMED_ENTRIES`) are read under their
new names, and a ``training`` record's ``eval_stride`` of ``null``, which stood for its ``stride``, as that
stride (:func:`upgraded`), so the bundled cards are read as they were written.
"""

from __future__ import annotations

import json
import types
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import Any, Union, get_args, get_origin, get_type_hints

from ..arguments import is_number
from ..bounds import Bounds
from ..morphology import Morphology
from ..signals import check_signals
from ..timing import DEFAULT_CONTROL_DT
from .recipe import RENAMED_SETTINGS, AdaptationConfig, TrainConfig, settings

SCHEMA_VERSION = 1
"""The layout of ``card.json`` that this pi-gym reads and writes, its ``schema_version`` entry."""

CARD_KEYS = (
    "schema_version", "name", "model", "robots", "signals", "window", "base", "grid", "legs", "imu_site",
    "encoding_version", "control_dt", "bounds", "normalization", "dataset", "training", "metrics",
    "temperature", "calibration",
)  # fmt: skip
"""The entries of ``card.json``, in the order :meth:`ModelCard.to_dict` writes them."""

RENAMED_ENTRIES = {"standardisation": "normalization"}
"""Entries of ``card.json`` renamed since cards were written, old name -> new; the settings of its
``training`` record renamed are :data:`~pi_gym.contact.recipe.RENAMED_SETTINGS`. :func:`upgraded` renames
both."""

REQUIRED_KEYS = (
    "name", "model", "robots", "signals", "window", "grid", "legs", "encoding_version", "bounds", "dataset",
    "training", "metrics",
)  # fmt: skip
"""The entries every card has; the others take their defaults where a card lacks them."""


@dataclass(frozen=True)
class ModelSpec:
    """The model a card describes (:func:`~pi_gym.contact.models.build_model` makes it).

    Args:
        kind: Its kind, one of :data:`~pi_gym.contact.models.MODELS`.
        config: Its constructor's arguments, as JSON holds them (a tuple as a list).
    """

    kind: str
    config: dict[str, Any]

    def __post_init__(self) -> None:
        object.__setattr__(self, "config", _json(self.config))


@dataclass(frozen=True)
class DatasetRecord:
    """The data a model learnt from.

    Args:
        dirs: The dataset directories, as given to training.
        commands: The ``pi-gym collect`` command that wrote each directory (None for data pi-gym did not
            collect).
        controllers: The controllers of their episodes (None: not recorded, in cards before ``b2-v2``).
        behaviours: The behaviours of their episodes (None: not recorded, as ``controllers``).
        note: A remark written into the card by hand, e.g. how directories were derived from others.
    """

    dirs: tuple[str, ...]
    commands: tuple[str | None, ...]
    controllers: tuple[str, ...] | None = None
    behaviours: tuple[str, ...] | None = None
    note: str | None = None


@dataclass(frozen=True)
class TrainingRecord:
    """How a model was trained: the run's settings and what the run measured.

    In ``card.json`` one object holds the settings (:func:`~pi_gym.contact.recipe.settings`: the recipe's
    and its adaptation's side by side) and the entries below; a setting an older card lacks takes its
    default, which is what that card's training ran with.

    Args:
        config: The run's settings.
        train_windows: Windows in the training set.
        val_windows: Windows in the validation set.
        seconds: Seconds the fit took.
        epochs_run: Epochs trained.
        best_val_loss: The least validation loss of any epoch.
        torch_threads: Torch threads the run used.
        command: The ``pi-gym train-contact`` command that reruns it (None in cards before ``b2-v3``).
    """

    config: TrainConfig
    train_windows: int
    val_windows: int
    seconds: float
    epochs_run: int
    best_val_loss: float
    torch_threads: int
    command: str | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainingRecord:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: If ``data`` has an entry that is neither a setting nor a field, or lacks one.
        """
        recipe = [f.name for f in fields(TrainConfig) if f.name != "adaptation"]
        adaptation = [f.name for f in fields(AdaptationConfig)]
        own = [f.name for f in fields(cls) if f.name != "config"]
        _check_keys(data, [*recipe, *adaptation, *own], "the card's training record")
        knobs = _build(AdaptationConfig, _part(data, adaptation), "the card's training record")
        config = _build(TrainConfig, _part(data, recipe), "the card's training record", adaptation=knobs)
        return _build(cls, _part(data, own), "the card's training record", config=config)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the record: every setting, then the run's measurements."""
        run = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "config"}
        return _json({**{name: value for name, value, _ in settings(self.config)}, **run})


@dataclass(frozen=True)
class ModelCard:
    """A saved contact model's card, the entries of its ``card.json``.

    Args:
        name: The model's name.
        model: Its kind and constructor arguments.
        robots: The robots it was trained on (those of ``unlabelled`` data included).
        signals: The signals it reads.
        window: Its window length, in steps.
        morphology: The training data's legs and PI grid; in ``card.json`` its entries ``base``, ``grid``,
            ``legs`` and ``imu_site`` (:meth:`~pi_gym.morphology.Morphology.to_dict`) are top-level ones.
        encoding_version: The PI encoding it was trained on (:data:`~pi_gym.encoding.ENCODING_VERSION`).
        bounds: The PI bounds by robot; None for a model of raw windows.
        dataset: The data it learnt from.
        training: How it was trained.
        metrics: What was measured: ``test`` (the test split's :func:`~pi_gym.contact.contact_metrics`),
            ``test_unlabelled``, per-robot tables, ``agreement`` with the simulator; free-form tables.
        control_dt: Seconds per step of its data, or by robot where its robots were sampled at different
            rates (``{"b2": 0.026, "go1": 0.02}``). Default (a card without it, or ``null``):
            :data:`~pi_gym.timing.DEFAULT_CONTROL_DT`, at which ``pi-gym collect`` sampled every dataset
            before cards recorded their rate.
        normalization: A raw-window model normalized per robot: each robot's feature ``mean`` and
            ``std`` (None: one normalization, in the weights).
        temperature: The softmax temperature its logits are divided by (default 1: not calibrated).
        calibration: The per-foot expected calibration error before and at ``temperature`` and the split
            it was fitted on (None: not calibrated).

    Example:
        >>> from pi_gym.contact.head import load_model
        >>> _, card = load_model("b2")
        >>> card.model.kind, card.robots, card.control_dt, card.training.config.reset_steps
        ('light_cnn', ('b2',), 0.02, 10)
        >>> ModelCard.from_dict(card.to_dict()) == card
        True
    """

    name: str
    model: ModelSpec
    robots: tuple[str, ...]
    signals: tuple[str, ...]
    window: int
    morphology: Morphology
    encoding_version: int
    bounds: dict[str, Bounds] | None
    dataset: DatasetRecord
    training: TrainingRecord
    metrics: dict[str, Any]
    control_dt: float | dict[str, float] = DEFAULT_CONTROL_DT
    normalization: dict[str, dict[str, list[float]]] | None = None
    temperature: float = 1.0
    calibration: dict[str, Any] | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelCard:
        """The card of a ``card.json`` object; inverse of :meth:`to_dict`.

        Renamed entries may have their old names (:func:`upgraded`).

        Raises:
            ValueError: In one line, if ``data`` has an unknown entry (naming it and the known ones), lacks
                a required one, holds one under its old and its new name, or is of another schema version.
        """
        data = upgraded(data)
        _check_keys(data, CARD_KEYS, "the model card")
        version = data.get("schema_version", SCHEMA_VERSION)
        if version != SCHEMA_VERSION:
            raise ValueError(
                f"the model card is of schema version {version!r}; this pi-gym reads version "
                f"{SCHEMA_VERSION} (and cards written before versions, without one): update pi-gym"
            )
        missing = [k for k in REQUIRED_KEYS if k not in data]
        if missing:
            raise ValueError(f"the model card lacks the entries {missing}")
        bounds = data["bounds"]
        control_dt, temperature = data.get("control_dt"), data.get("temperature", 1.0)
        control_dt = DEFAULT_CONTROL_DT if control_dt is None else control_dt  # cards written before it
        rates = control_dt.values() if isinstance(control_dt, Mapping) else [control_dt]
        if not rates or not all(is_number(r, 0) for r in rates):
            raise ValueError(f"the model card's control_dt must be seconds > 0, got {control_dt!r}")
        if not is_number(temperature, 0):
            raise ValueError(f"the model card's temperature must be a finite number > 0, got {temperature!r}")
        return cls(
            name=data["name"],
            model=_build(ModelSpec, data["model"], "the card's model"),
            robots=tuple(data["robots"]),
            signals=check_signals(data["signals"]),
            window=data["window"],
            morphology=Morphology.from_dict(data),
            encoding_version=data["encoding_version"],
            bounds=None if bounds is None else {r: Bounds.from_dict(b) for r, b in bounds.items()},
            dataset=_build(DatasetRecord, data["dataset"], "the card's dataset record"),
            training=TrainingRecord.from_dict(data["training"]),
            metrics=data["metrics"],
            control_dt=control_dt,
            normalization=data.get("normalization"),
            temperature=temperature,
            calibration=data.get("calibration"),
        )

    def to_dict(self) -> dict[str, Any]:
        """The ``card.json`` object of this card, every entry of :data:`CARD_KEYS` in that order."""
        return _json({
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
            "model": asdict(self.model),
            "robots": self.robots,
            "signals": self.signals,
            "window": self.window,
            **self.morphology.to_dict(),
            "encoding_version": self.encoding_version,
            "control_dt": self.control_dt,
            "bounds": None if self.bounds is None else {r: b.to_dict() for r, b in self.bounds.items()},
            "normalization": self.normalization,
            "dataset": asdict(self.dataset),
            "training": self.training.to_dict(),
            "metrics": self.metrics,
            "temperature": self.temperature,
            "calibration": self.calibration,
        })  # fmt: skip

    @classmethod
    def from_json(cls, path: str | Path) -> ModelCard:
        """The card in the JSON file ``path`` (a model directory's ``card.json``).

        Raises:
            ValueError: Naming ``path``, if it cannot be read, is not JSON or is no card (:meth:`from_dict`).
        """
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise ValueError(f"{path} is not a readable model card: {err}") from None
        try:
            return cls.from_dict(data)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None

    def to_json(self, path: str | Path) -> None:
        """Write the card to the JSON file ``path``; :meth:`from_json` reads it back equal."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    @property
    def made_per_robot(self) -> bool:
        """Whether a head of this card reads each robot its own way, so that it is made for one robot.

        A raw-window card normalized per robot (``normalization``) or a card of robots sampled at
        different rates (``control_dt`` by robot) is.
        """
        return bool(self.normalization) or isinstance(self.control_dt, dict)

    def control_dt_for(self, robot: str | None = None) -> float:
        """Seconds per step of the data the model learnt from; ``robot``'s, if its robots' rates differ.

        Raises:
            ValueError: For a card of several rates, if ``robot`` is not one of its robots.

        Example:
            >>> from dataclasses import replace
            >>> from pi_gym.contact.head import load_model
            >>> card = replace(load_model("quadrupeds")[1], control_dt={"b2": 0.026, "go1": 0.02})
            >>> card.control_dt_for("b2")
            0.026
        """
        rate = self.control_dt
        if not isinstance(rate, dict):
            return float(rate)
        if robot is None:
            raise ValueError(
                f"contact head {self.name!r} learnt its robots at different sample periods {rate} s: say "
                f"which robot it reads, robot= one of {list(rate)}"
            )
        if robot not in rate:
            raise ValueError(
                f"contact head {self.name!r} learnt its robots at the sample periods {rate} s, but no "
                f"rate of {robot!r}'s was recorded (its data has none)"
            )
        return float(rate[robot])

    def check_robot(self, robot: str) -> None:
        """Refuse a robot the model was not trained on, naming its robots."""
        if robot not in self.robots:
            raise ValueError(
                f"contact head {self.name!r} was trained on robots {list(self.robots)}, not {robot!r}; "
                f"train one on {robot} with `pi-gym train-contact`"
            )


def upgraded(data: Mapping[str, Any]) -> dict[str, Any]:
    """The ``card.json`` object ``data`` in today's terms: renamed entries under their new names, in place.

    The renamed entries are :data:`RENAMED_ENTRIES` and, in the ``training`` record,
    :data:`~pi_gym.contact.recipe.RENAMED_SETTINGS`. A record whose ``eval_stride`` is ``null`` (or absent)
    was written when that stood for ``stride``, the test windows its ``metrics["test"]`` were scored on: it
    reads as that stride, and its ``command`` is given ``--eval-stride`` to rerun them where they were not
    every step. A card of today's terms is returned as it is.

    Raises:
        ValueError: If ``data`` is no JSON object, or holds an entry under both its old and new names.

    Example:
        >>> upgraded({"name": "h", "standardisation": None, "training": {"versions": ["noisy"]}})
        {'name': 'h', 'normalization': None, 'training': {'readings': ['noisy'], 'eval_stride': 1}}
        >>> upgraded({"name": "h", "training": {"stride": 30, "eval_stride": None}})["training"]
        {'stride': 30, 'eval_stride': 30}
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a model card is a JSON object, got {type(data).__name__}")
    card = _renamed(data, RENAMED_ENTRIES, "the model card")
    if isinstance(card.get("training"), Mapping):  # (not an object: refused by the record's checks)
        card["training"] = _explicit_eval_stride(
            _renamed(card["training"], RENAMED_SETTINGS, "the card's training record")
        )
    return card


def _explicit_eval_stride(run: dict[str, Any]) -> dict[str, Any]:
    """A training record whose ``eval_stride`` is ``null`` or absent, as recorded before it defaulted to 1.

    That stood for its ``stride``, which is set; its ``command`` (if any) is given ``--eval-stride`` where
    that stride is not today's default, so that it reruns the test windows the card was scored on.
    """
    if run.get("eval_stride") is not None:
        return run
    stride = run.get("stride", 1)
    command = run.get("command")
    if command is not None and stride != 1:
        run = {**run, "command": f"{command} --eval-stride {stride}"}
    return {**run, "eval_stride": stride}


def _renamed(data: Mapping[str, Any], renamed: Mapping[str, str], what: str) -> dict[str, Any]:
    """``data`` with the entries of ``renamed``'s old names under the new ones, refused under both."""
    both = [f"{old!r} (now {new!r})" for old, new in renamed.items() if old in data and new in data]
    if both:
        raise ValueError(f"{what} holds {', '.join(both)} under both its old and its new name")
    return {renamed.get(k, k): v for k, v in data.items()}


def _check_keys(data: Mapping[str, Any], known: Sequence[str], what: str) -> None:
    """Refuse the entries of ``data`` that are not ``known``, naming them and the known ones."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{what} is a JSON object, got {type(data).__name__}")
    unknown = [k for k in data if k not in known]
    if unknown:
        raise ValueError(f"{what} has the unknown entries {unknown}; it takes {list(known)}")


def _part(data: Mapping[str, Any], keys: Sequence[str]) -> dict[str, Any]:
    """The entries of ``data`` among ``keys``."""
    return {k: data[k] for k in keys if k in data}


def _build(cls: type, data: Mapping[str, Any], what: str, **given: Any) -> Any:
    """The dataclass ``cls`` of the JSON object ``data`` and the fields ``given``.

    A list becomes a tuple where ``cls`` types its field as one.

    Raises:
        ValueError: If ``data`` has an entry ``cls`` has no field for, or lacks a field without default.
    """
    _check_keys(data, [f.name for f in fields(cls) if f.name not in given], what)
    required = [f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING]
    missing = [k for k in required if k not in data and k not in given]
    if missing:
        raise ValueError(f"{what} lacks the entries {missing}")
    hints = get_type_hints(cls)
    values = {k: tuple(v) if isinstance(v, list) and _is_tuple(hints[k]) else v for k, v in data.items()}
    return cls(**values, **given)


def _is_tuple(hint: Any) -> bool:
    """Whether ``hint`` is a tuple type, or one of a union (``tuple[str, ...] | None``)."""
    options = get_args(hint) if get_origin(hint) in (Union, types.UnionType) else (hint,)
    return any(get_origin(o) is tuple for o in options)


def _json(value: Any) -> Any:
    """``value`` with every tuple a list, recursively: as ``json.loads(json.dumps(value))`` gives it."""
    if isinstance(value, Mapping):
        return {k: _json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json(v) for v in value]
    return value
