"""The data windows a contact model learns from and is scored on, and how each robot's windows are read.

Datasets are split as a run says (:func:`load_parts`): by episode (:func:`load_splits`), so no window is in
two splits, or by window (:class:`WindowSplit`), to measure what neighbouring windows leak.
:class:`TrainingData` holds a training run's splits and each robot's PI bounds or feature statistics, taken
from its own train episodes (:func:`dataset_bounds`, :func:`dataset_normalization`), and builds the run's
windows; :func:`split_groups` builds the windows a saved model is scored on, read by its card
(:func:`card_bounds`, :func:`robot_normalization`). Test windows are built a bounded group of episodes at a
time (:func:`episode_groups`), so that scoring every step of a large test split holds one group at once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from ..bounds import Bounds, percentile_bounds
from ..datasets import RolloutDataset
from ..datasets.reader import Owned, random_parts
from .card import ModelCard
from .head import set_normalization
from .inputs import ModelInput, model_inputs
from .models import get_model
from .recipe import TrainConfig

Windows = tuple[NDArray, NDArray[np.int64]]
"""Model inputs ``(N, ...)`` and their true contact states ``(N,)``."""

PARTS = ("train", "val", "test")
"""The parts of a split, in the order of :attr:`TrainConfig.split`'s fractions."""

GROUP_WINDOWS = 16_384
"""The most windows of a group of episodes (:func:`episode_groups`): some 350 MB of B2 PI tiles (21.6 kB a
window), 35 MB of its raw windows."""


def load_dataset(
    path: str | Path,
    window: int,
    signals: Sequence[str] | None,
    gaits: Sequence[str] | None = None,
    jitter: int | None = None,
) -> RolloutDataset:
    """The episodes of one dataset directory, of ``gaits`` only if given, windows ``jitter``-ed if given."""
    return keep_gaits(RolloutDataset(path, window, signals).jittered(jitter), gaits, path)


def keep_gaits(dataset: RolloutDataset, gaits: Sequence[str] | None, path: str | Path) -> RolloutDataset:
    """The episodes of ``dataset`` (of ``path``, which errors name) of one of ``gaits`` (all if None)."""
    if not gaits:
        return dataset
    try:
        return dataset.filter(gait=tuple(gaits))
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


def load_splits(
    path: str | Path,
    window: int,
    signals: Sequence[str] | None,
    gaits: Sequence[str] | None,
    split: Sequence[float],
    split_seed: int,
    jitter: int | None = None,
) -> dict[str, RolloutDataset]:
    """``{"train", "val", "test"}`` parts of one directory, split by episode; as :func:`load_dataset`.

    Example:
        >>> parts = load_splits("data/b2", 10, None, None, (0.7, 0.15, 0.15), 0)  # doctest: +SKIP
        >>> sorted(parts)  # doctest: +SKIP
        ['test', 'train', 'val']
    """
    parts = load_dataset(path, window, signals, gaits, jitter).split(split, seed=split_seed)
    return dict(zip(PARTS, parts, strict=True))


@dataclass(frozen=True)
class WindowSplit:
    """A split by window: the part that owns the window of each step of each episode.

    The window of a step is the one labelled with that step's contacts (ending ``lead`` steps later). A
    run's windows of a part are those of its ``first``, ``stride`` and ``reset_steps`` whose steps the part
    owns (:meth:`keep`), so runs of any window, ``first`` or stride share one split of a dataset.

    Args:
        owners: Per episode (its shard and key), the part of each of its steps, an index into :data:`PARTS`.

    Example:
        >>> ds = RolloutDataset("data/b2", 10)  # doctest: +SKIP
        >>> split = WindowSplit.draw(ds, (0.7, 0.15, 0.15), seed=0)  # doctest: +SKIP
        >>> x, contact = ds.raw_windows(stride=5)  # doctest: +SKIP
        >>> test = x[split.keep(ds, "test", None, 5)]  # doctest: +SKIP
    """

    owners: dict[tuple[Path, str], NDArray[np.int8]]

    @classmethod
    def draw(cls, dataset: RolloutDataset, fractions: Sequence[float], seed: int) -> WindowSplit:
        """Every step of ``dataset``'s episodes, pooled and cut at random into parts of ``fractions``.

        Cut as :meth:`~pi_gym.datasets.RolloutDataset.split` cuts episodes (:func:`random_parts`), so each
        part owns its fraction of the steps within one.
        """
        steps = [e.steps for e in dataset.episodes]
        owner = np.empty(sum(steps), np.int8)
        for part, steps_of_part in enumerate(random_parts(len(owner), fractions, seed)):
            owner[steps_of_part] = part
        ends = zip(dataset.episodes, np.cumsum(steps, dtype=int), strict=True)
        return cls({(e.shard, e.key): owner[end - e.steps : end] for e, end in ends})

    def keep(
        self,
        dataset: RolloutDataset,
        part: str,
        first: int | None,
        stride: int,
        reset_steps: int = 0,
        lead: int = 0,
    ) -> NDArray[np.bool_]:
        """Which of the windows of ``dataset`` that ``model_inputs`` takes ``part`` owns, in its order.

        The windows :func:`~pi_gym.contact.inputs.model_inputs` takes with ``first``, ``stride``,
        ``reset_steps`` and ``lead``; ``dataset``'s episodes are some of those the split was drawn on.
        """
        owns, read = self.owns(part), (first, stride, reset_steps, lead)
        return np.concatenate([owns(e, dataset.labelled_steps(e.steps, *read)) for e in dataset.episodes])

    def owns(self, part: str) -> Owned:
        """Which of an episode's steps ``part`` owns, as a reading's ``owned`` (only those windows are built).

        Example:
            >>> split = WindowSplit({(Path("s.h5"), "e0"): np.array([0, 2, 1, 2], np.int8)})
            >>> episode = type("Episode", (), {"shard": Path("s.h5"), "key": "e0"})
            >>> split.owns("test")(episode, np.array([1, 2, 3])).tolist()
            [True, False, True]
        """
        index = PARTS.index(part)
        return lambda episode, steps: self.owners[(episode.shard, episode.key)][steps] == index


def load_parts(
    path: str | Path,
    window: int,
    signals: Sequence[str] | None,
    run: TrainConfig,
    gaits: Sequence[str] | None = None,
) -> tuple[dict[str, RolloutDataset], WindowSplit | None]:
    """The ``{"train", "val", "test"}`` parts of one directory as ``run`` splits it, and its split by window.

    Split by episode: the parts of :func:`load_splits` of the run's gaits, each then kept to ``gaits``'
    episodes (so a test part of some of the gaits holds no training episode), and None. Split by window:
    the split of the run's gaits' episodes, so that ``gaits`` (some of them) keep the windows they had in
    training, and every part holds every episode of ``gaits``.

    Raises:
        ValueError: If ``gaits`` are not some of the gaits of a run split by window.

    Example:
        >>> run = TrainConfig(("data/b2",), model="mlp", split_by="window")
        >>> parts, split = load_parts("data/b2", 10, None, run)  # doctest: +SKIP
        >>> owned = split.keep(parts["test"], "test", None, 1)  # doctest: +SKIP
    """
    jitter = run.adaptation.jitter
    if run.split_by == "episode":
        parts = load_splits(path, window, signals, run.gaits, run.split, run.split_seed, jitter)
        return {name: keep_gaits(part, gaits, path) for name, part in parts.items()}, None
    if gaits and run.gaits and set(gaits) - set(run.gaits):
        raise ValueError(
            f"{path}: a model split by window is scored on windows of its gaits {list(run.gaits)}, not "
            f"{list(gaits)}"
        )
    dataset = load_dataset(path, window, signals, run.gaits, jitter)
    split = WindowSplit.draw(dataset, run.split, run.split_seed)
    return dict.fromkeys(PARTS, keep_gaits(dataset, gaits, path)), split


def part_inputs(
    kind: ModelInput,
    dataset: RolloutDataset,
    bounds: Bounds | None,
    first: int | None,
    stride: int,
    reset_steps: int = 0,
    lead: int = 0,
    split: WindowSplit | None = None,
    part: str | None = None,
) -> Windows:
    """:func:`~pi_gym.contact.inputs.model_inputs`, of a split by window only the windows ``part`` owns.

    Every window of ``dataset`` if ``split`` or ``part`` is None: a split by episode, whose parts are
    their episodes. Split by window, only the windows ``part`` owns are built (:meth:`WindowSplit.owns`),
    so that a part of a large dataset costs its own share of the time and memory, not that of every window.
    """
    owned = None if split is None or part is None else split.owns(part)
    return model_inputs(kind, dataset, bounds, first, stride, reset_steps, lead, owned)


def episode_groups(
    dataset: RolloutDataset,
    first: int | None,
    stride: int,
    reset_steps: int = 0,
    lead: int = 0,
    windows: int | None = None,
) -> Iterator[RolloutDataset]:
    """``dataset``'s episodes in consecutive groups of at most ``windows`` windows (a longer episode alone).

    The windows of ``first``, ``stride``, ``reset_steps`` and ``lead``
    (:meth:`~pi_gym.datasets.RolloutDataset.labelled_steps`), counted without reading an episode; the
    groups' windows, in their order, are the dataset's. ``windows`` defaults to :data:`GROUP_WINDOWS`.

    Example:
        >>> ds = RolloutDataset("data/b2", 10)  # doctest: +SKIP
        >>> groups = list(episode_groups(ds, None, 1, windows=5000))  # doctest: +SKIP
        >>> sum(len(group.episodes) for group in groups) == len(ds.episodes)  # doctest: +SKIP
        True
    """
    limit = GROUP_WINDOWS if windows is None else windows
    group: list[int] = []
    count = 0
    for i, episode in enumerate(dataset.episodes):
        n = len(dataset.labelled_steps(episode.steps, first, stride, reset_steps, lead))
        if group and count + n > limit:
            yield dataset.subset(group)
            group, count = [], 0
        group.append(i)
        count += n
    if group:
        yield dataset.subset(group)


def keep_frictions(dataset: RolloutDataset, frictions: Sequence[float] | None) -> RolloutDataset:
    """The episodes of ``dataset`` on one of ``frictions`` (all if None)."""
    return dataset.filter(friction=tuple(float(f) for f in frictions)) if frictions else dataset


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


def dataset_bounds(dataset: RolloutDataset, stride: int = 10, split: WindowSplit | None = None) -> Bounds:
    """Percentile bounds of a dataset's signals (every ``stride``-th step), as a head trained on it uses.

    Of a train part split by window (``split``), of the steps it owns only.
    """
    bounds = percentile_bounds(_samples(dataset, stride, split), dataset.layout)
    bounds.meta["robot"] = dataset.robot
    return bounds


def dataset_normalization(
    dataset: RolloutDataset, stride: int = 10, split: WindowSplit | None = None
) -> dict[str, list[float]]:
    """Mean and std of a dataset's features (every ``stride``-th step), as a per-robot raw-window model uses.

    Of a train part split by window (``split``), of the steps it owns only.

    Example:
        >>> scale = dataset_normalization(RolloutDataset("data/b2", 10))  # doctest: +SKIP
        >>> len(scale["mean"]) == len(scale["std"])  # doctest: +SKIP
        True
    """
    x = _samples(dataset, stride, split)
    return {"mean": x.mean(0).tolist(), "std": np.maximum(x.std(0), 1e-6).tolist()}


def _samples(dataset: RolloutDataset, stride: int, split: WindowSplit | None) -> NDArray[np.float64]:
    """The samples of every ``stride``-th step of a dataset, of its train windows if ``split`` by window."""
    return dataset.samples(stride=stride, owned=None if split is None else split.owns("train"))[0]


def normalized(x: NDArray, scale: dict[str, list[float]] | None) -> NDArray:
    """Raw windows ``(N, w, D)`` normalized by ``scale`` (:func:`dataset_normalization`), or as given."""
    if scale is None:
        return x
    return ((x - np.asarray(scale["mean"])) / np.asarray(scale["std"])).astype(np.float32)


@dataclass(frozen=True)
class TrainingData:
    """A training run's datasets split as it says, and how it reads each robot's windows.

    Args:
        config: The run.
        dirs: Each directory of ``config.data``'s splits, in its order.
        unlabelled: Each robot of ``config.adaptation.unlabelled``'s splits, its directories joined.
        robots: The robots of ``config.data`` (in robot order, :func:`join_by_robot`), then the unlabelled
            ones.
        bounds: Each robot's PI bounds, of its train episodes on ``config.frictions`` (a PI model only).
        scales: Each robot's feature mean and std, as ``bounds`` (``config.normalize == "per_robot"``).
        window_split: The split of ``config.data``'s windows, if it is split by window; every part of
            ``dirs`` then holds every episode.

    Example:
        >>> data = TrainingData.load(TrainConfig(("data/b2",), model="mlp"))  # doctest: +SKIP
        >>> x, states = data.labelled("train")  # doctest: +SKIP
    """

    config: TrainConfig
    dirs: list[dict[str, RolloutDataset]]
    unlabelled: list[dict[str, RolloutDataset]]
    robots: list[str]
    bounds: dict[str, Bounds]
    scales: dict[str, dict[str, list[float]]]
    window_split: WindowSplit | None = None

    @classmethod
    def load(cls, config: TrainConfig) -> TrainingData:
        """The splits of ``config``'s data and its robots' bounds or statistics.

        Raises:
            ValueError: If a robot is both in ``data`` and in ``unlabelled``.
        """
        reading = (config.window_length, config.signals, config)
        loaded = [load_parts(p, *reading) for p in config.data]
        dirs = [parts for parts, _ in loaded]
        owners = {k: v for _, s in loaded if s for k, v in s.owners.items()}  # of every directory
        split = WindowSplit(owners) if config.split_by == "window" else None
        parts = join_by_robot(dirs)
        unlabelled = join_by_robot([load_parts(p, *reading)[0] for p in config.adaptation.unlabelled])
        robots, new = ([p["train"].robot for p in ps] for ps in (parts, unlabelled))
        if set(robots) & set(new):
            raise ValueError(
                f"robots {sorted(set(robots) & set(new))} are in both data and unlabelled: a robot's "
                "contacts are used or not"
            )
        train = {p["train"].robot: keep_frictions(p["train"], config.frictions) for p in parts + unlabelled}
        uses_pis = get_model(config.model).input_kind is ModelInput.PI_TILES
        per_robot = config.normalize == "per_robot"
        return cls(
            config, dirs, unlabelled, robots + new,
            bounds={r: dataset_bounds(d, 10, split) for r, d in train.items()} if uses_pis else {},
            scales={r: dataset_normalization(d, 10, split) for r, d in train.items()} if per_robot else {},
            window_split=split,
        )  # fmt: skip

    @property
    def kind(self) -> ModelInput:
        """What the run's model reads."""
        return get_model(self.config.model).input_kind

    def windows(
        self, datasets: Sequence[tuple[RolloutDataset, int]], reset_weight: int = 1, part: str | None = None
    ) -> Windows:
        """Model inputs and true contact states of ``(dataset, stride)`` pairs, concatenated.

        The windows end at the run's ``first`` step and every ``stride`` steps, plus its ``reset_steps``
        windows, ``lead`` steps after the step they are labelled with; ``reset_weight - 1`` more copies of
        each dataset's reset windows follow its windows. Split by window, only those ``part`` owns (the
        datasets are of ``config.data``; None: every window, as of unlabelled robots, split by episode).
        """
        config, xs, ys = self.config, [], []
        for d, stride in datasets:
            read = (config.reset_steps, config.adaptation.lead, self.window_split, part)
            x, y = part_inputs(self.kind, d, self.bounds.get(d.robot), config.first, stride, *read)
            if reset_weight > 1:  # the reset windows alone: the strided ones would start past every episode
                x0, y0 = part_inputs(self.kind, d, self.bounds.get(d.robot), 2**62, 1, *read)
                x, y = (np.concatenate([a, *[a0] * (reset_weight - 1)]) for a, a0 in ((x, x0), (y, y0)))
            xs.append(normalized(x, self.scales.get(d.robot)))
            ys.append(y)
        return np.concatenate(xs), np.concatenate(ys)

    def grouped(
        self, datasets: Sequence[tuple[RolloutDataset, int]], part: str | None = None
    ) -> Iterator[Windows]:
        """:meth:`windows` of ``(dataset, stride)`` pairs, each window once, a group of episodes at a time.

        The groups of each dataset in turn (:func:`episode_groups`); their windows, in their order, are
        those of :meth:`windows` of all the pairs.
        """
        config = self.config
        for d, stride in datasets:
            for group in episode_groups(d, config.first, stride, config.reset_steps, config.adaptation.lead):
                yield self.windows([(group, stride)], part=part)

    def parts(self, part: str) -> list[tuple[RolloutDataset, int]]:
        """The ``(dataset, stride)`` pairs of ``config.data``'s ``part``: ``train``, ``val`` or ``test``.

        Of each directory, by robot. Training and validation windows are of ``config.frictions``, each
        directory's stride (``data_strides``) and every reading; test windows are of every friction, every
        ``eval_stride`` steps (by default every step), noisy.
        """
        config = self.config
        if part == "test":
            frictions, clean, strides = None, [False], (config.eval_stride,) * len(self.dirs)
        else:
            frictions, clean = config.frictions, [r == "clean" for r in config.readings]
            strides = config.data_strides or (config.stride,) * len(self.dirs)
        return [
            (keep_frictions(d[part], frictions).reading(clean=c), stride)
            for robot in self.robots
            for d, stride in zip(self.dirs, strides, strict=True)
            if d[part].robot == robot
            for c in clean
        ]

    def labelled(self, part: str) -> Windows:
        """The windows of ``config.data``'s ``part`` episodes (:meth:`parts`), all at once.

        The reset windows of the training and validation sets are taken ``reset_weight`` times, those of
        the test set once; to score the test set, :meth:`grouped` reads it a group at a time.
        """
        reset_weight = 1 if part == "test" else self.config.adaptation.reset_weight
        return self.windows(self.parts(part), reset_weight, part)


@dataclass(frozen=True)
class Selection:
    """Which windows of a dataset directory a saved model is scored on.

    Args:
        data: A dataset directory.
        split: ``"all"`` episodes, or the ``"train"``, ``"val"`` or ``"test"`` part of the split the model was
            trained with (same fractions, seed and gaits; of a split by window, the same windows).
        frictions: Keep only episodes on these frictions.
        gaits: Keep only these gaits (default: the model's training gaits).
        stride: Score every ``stride``-th step of each episode (1: every step); by default the card's
            evaluation stride, as the model was scored when it was trained.
        bounds: The bounds a PI model encodes with (default: its card's for the dataset's robot; for a robot
            it was not trained on, percentile bounds of the evaluated signals themselves, a calibration
            without labels, which is logged).

    Example:
        >>> Selection("data/b2", "test", frictions=[0.2], stride=1).frictions
        (0.2,)
        >>> Selection("data/b2", "tset")
        Traceback (most recent call last):
        ...
        ValueError: split must be all, train, val or test, got 'tset'
    """

    data: str | Path
    split: str = "test"
    frictions: tuple[float, ...] | None = None
    gaits: tuple[str, ...] | None = None
    stride: int | None = None
    bounds: Bounds | None = None

    def __post_init__(self) -> None:
        if self.split not in ("all", *PARTS):
            raise ValueError(f"split must be all, train, val or test, got {self.split!r}")
        if self.stride is not None and self.stride < 1:
            raise ValueError(f"stride must be >= 1 (1: every step), got {self.stride}")
        for name in ("frictions", "gaits"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, tuple(getattr(self, name)))

    @classmethod
    def of(cls, selection: Selection | str | Path) -> Selection:
        """``selection``, or every default of a dataset directory's (its test split)."""
        return selection if isinstance(selection, Selection) else cls(selection)


def split_groups(
    model: nn.Module,
    card: ModelCard,
    selection: Selection | str | Path,
    log: Callable[[str], None] = print,
) -> tuple[Iterator[Windows], RolloutDataset]:
    """The inputs and true states of the windows a saved model is scored on, by group, and their dataset.

    The windows of :func:`~pi_gym.contact.evaluate.predict_split`, of ``selection`` (a dataset directory: its
    test split), a group of the returned dataset's episodes at a time (:func:`episode_groups`); their
    windows, in their order, are those of the dataset's episodes. A model split by window is scored on the
    windows of ``split`` that its training split drew (:func:`load_parts`). A raw-window model normalized
    per robot is set to the dataset's robot first (:func:`robot_normalization`): to its card's statistics,
    or, for a robot the card does not know, to the mean and std of all its windows, which are then read
    whole (raw windows are some 2 kB each).

    Raises:
        ValueError: If the split holds no episode; once the groups are read, if they hold no window.

    Example:
        >>> model, card = load_model("b2")  # doctest: +SKIP
        >>> groups, test = split_groups(model, card, Selection("data/b2", stride=1))  # doctest: +SKIP
        >>> sum(len(states) for _, states in groups)  # doctest: +SKIP
    """
    s = Selection.of(selection)
    data, split, bounds = s.data, s.split, s.bounds
    run = card.training.config
    gaits, by_window = s.gaits or run.gaits, None
    if split == "all":
        dataset = load_dataset(data, card.window, card.signals, gaits, run.adaptation.jitter)
    else:
        parts, by_window = load_parts(data, card.window, card.signals, run, gaits)
        dataset = parts[split]
        if not dataset.episodes:
            total = sum(len(p.episodes) for p in parts.values())
            raise ValueError(
                f"{data}: the {split} split ({list(run.split)} of its episodes by episode) holds none of "
                f"its {total} episodes; score them all with --split all"
            )
    try:
        dataset = keep_frictions(dataset, s.frictions)
    except ValueError as err:
        raise ValueError(f"{data} ({split} episodes): {err}") from None
    kind = model.input_kind
    if kind is ModelInput.PI_TILES and bounds is None:
        bounds = card_bounds(card, dataset, log)
    read = (run.first, s.stride or run.eval_stride, run.reset_steps, run.adaptation.lead)

    def windows() -> Iterator[Windows]:
        scored = 0
        for group in episode_groups(dataset, *read):
            x, states = part_inputs(kind, group, bounds, *read, by_window, split)
            scored += len(states)
            yield x, states
        if not scored:
            raise ValueError(
                f"{data}: the {split} split ({list(run.split)} of its windows by window) holds none of the "
                "windows scored; score them all with --split all"
            )

    groups = windows()
    if card.normalization and dataset.robot not in card.robots:  # by its own windows' mean and std
        whole = joined(groups)
        robot_normalization(model, card, dataset.robot, whole[0], log)
        groups = iter([whole])
    elif card.normalization:  # each robot by its card's statistics (a pooled model: as it was saved)
        set_normalization(model, card.normalization[dataset.robot])
    return groups, dataset


def split_inputs(
    model: nn.Module,
    card: ModelCard,
    selection: Selection | str | Path,
    log: Callable[[str], None] = print,
) -> tuple[NDArray, NDArray[np.int64], RolloutDataset]:
    """The windows of :func:`split_groups` all at once, for evaluations that change the model first.

    Example:
        >>> model, card = load_model("b2-mlp")  # doctest: +SKIP
        >>> x, states, test = split_inputs(model, card, "data/b2")  # doctest: +SKIP
    """
    groups, dataset = split_groups(model, card, selection, log)
    return (*joined(groups), dataset)


def joined(groups: Iterable[Windows]) -> Windows:
    """Groups of windows (:func:`split_groups`, :meth:`TrainingData.grouped`), concatenated."""
    xs, states = zip(*groups, strict=True)
    return np.concatenate(xs), np.concatenate(states)


def card_bounds(card: ModelCard, dataset: RolloutDataset, log: Callable[[str], None] = print) -> Bounds:
    """A PI model's bounds for ``dataset``'s robot: its card's, or for another robot its own signals'."""
    if card.bounds and dataset.robot in card.bounds:
        return card.bounds[dataset.robot]
    log(f"{dataset.robot} is not among the model's robots {list(card.robots)}: bounds from its signals")
    return dataset_bounds(dataset)


def robot_normalization(
    model: nn.Module, card: ModelCard, robot: str, x: NDArray, log: Callable[[str], None] = print
) -> None:
    """Normalize a raw-window model for ``robot``, whose windows ``x`` it is about to read.

    A robot of the card keeps the card's statistics (a per-robot card's for that robot, else the pooled
    ones the model was saved with); a robot the card does not know is normalized by ``x``'s own mean and
    std, a calibration without labels (logged), as :func:`card_bounds` calibrates a PI model. For a
    per-robot card that stands for the robot's statistics followed by the model's own scaling, which the
    card does not keep apart; that scaling is about the identity (it was fitted on windows already
    normalized robot by robot).
    """
    if robot in card.robots:
        if card.normalization:
            set_normalization(model, card.normalization[robot])
        return
    log(f"{robot} is not among the model's robots {list(card.robots)}: normalized by its signals")
    model.normalize(torch.from_numpy(x))
