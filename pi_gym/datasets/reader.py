"""The reader of rollout datasets: episodes, filters and splits, and windows of raw signals or PI tiles.

Windows never cross episode boundaries: a window ends at step ``t`` of one episode and holds steps
``t - w + 1 .. t``; its label is the contact at step ``t``. Before step ``w - 1`` the window reaches back
before the episode's first sample: those slots hold the first sample, as :meth:`PIEncoder.reset
<pi_gym.encoding.PIEncoder.reset>` fills them when an env wrapper resets (:func:`stream_windows`), so the
early windows are the pictures a policy or a contact head sees in the first steps of an episode.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..bounds import Bounds
from ..encoding import PIEncoder
from ..signals import Layout, check_signals
from .contact_states import contact_state
from .format import EpisodeInfo, ShardMeta, read_episode, read_index, shard_paths
from .tiles import pi_tiles


def random_parts(n: int, fractions: Sequence[float], seed: int) -> list[NDArray[np.int64]]:
    """``range(n)`` in a random order drawn by ``seed``, cut at the rounded cumulative ``fractions``.

    Each part holds its fraction of the ``n`` items within one.

    Example:
        >>> [len(p) for p in random_parts(10, (0.7, 0.15, 0.15), seed=0)]
        [7, 1, 2]
    """
    order = np.random.default_rng(seed).permutation(n)
    cuts = np.round(np.cumsum([0, *fractions]) / sum(fractions) * n).astype(int)
    return [order[a:b] for a, b in itertools.pairwise(cuts)]


Owned = Callable[[EpisodeInfo, NDArray[np.intp]], NDArray[np.bool_]]
"""Which of an episode's labelled steps a reading keeps: ``owned(episode, steps)``, a bool per step."""


class RolloutDataset:
    """The episodes of a directory of shards, read as windows with contact labels.

    Every shard is opened when the dataset is built: a truncated or corrupt shard, or one of another format
    version, is an error that names it (collect it again with ``pi-gym collect``); nothing is skipped.

    Args:
        root: A directory of ``shard-NNNNN.h5`` files, or a list of shard paths.
        window: Window length ``w``.
        signals: Which signals to read (default: every signal of the files).
        clean: Read the clean signals instead of the noisy ones.

    Attributes:
        meta: What the shards share (robot, layout of the files, controller, collection settings).
        episodes: Where each episode lives, and its attributes.
        layout: The layout of the signals read; ``file_layout`` that of the files.

    Example:
        >>> ds = RolloutDataset("data/b2", window=10)  # doctest: +SKIP
        >>> for batch in ds.filter(gait="trot").pi_batches(bounds, batch_size=64):  # doctest: +SKIP
        ...     images, states = batch["images"], batch["state"]
    """

    def __init__(
        self,
        root: str | Path | Sequence[str | Path],
        window: int = 10,
        signals: Sequence[str] | None = None,
        *,
        clean: bool = False,
    ) -> None:
        paths = shard_paths(root) if isinstance(root, str | Path) else [Path(p) for p in root]
        if not paths:
            raise ValueError("give at least one shard")
        self.field = "clean_signals" if clean else "signals"
        self.episodes: list[EpisodeInfo] = []
        meta: ShardMeta | None = None
        for path in paths:
            file_meta, episodes = read_index(path)
            if meta is not None and _layout_key(file_meta) != _layout_key(meta):
                raise ValueError(
                    f"{path} holds robot {file_meta.robot!r} with signals {list(file_meta.layout.signals)}, "
                    f"the shards before it robot {meta.robot!r} with {list(meta.layout.signals)}: one "
                    "dataset, one robot and one layout"
                )
            if meta is not None and not np.isclose(file_meta.dt, meta.dt, equal_nan=True):
                raise ValueError(
                    f"{path} is sampled every {file_meta.dt} s, the shards before it every {meta.dt} s: one "
                    "dataset, one sample rate"
                )
            meta = file_meta
            self.episodes += episodes
        assert meta is not None
        self.meta = meta
        self.robot = meta.robot
        self.file_layout = meta.layout
        self.file_signals = meta.layout.signals
        self.jitter: int | None = None
        self._read(window, signals)

    def _read(self, window: int, signals: Sequence[str] | None) -> None:
        """Read windows of ``window`` steps of ``signals`` (default: the files' own) from now on."""
        if window < 3:
            raise ValueError(f"window must be >= 3, got {window}")
        self.window = int(window)
        self.signals = check_signals(signals) if signals is not None else self.file_signals
        missing = sorted(set(self.signals) - set(self.file_signals))
        if missing:
            raise ValueError(f"signals {missing} are not in the dataset, which has {list(self.file_signals)}")
        self.layout = Layout(self.signals, self.meta.morphology)

    def __len__(self) -> int:
        """Number of windows."""
        return sum(max(e.steps - self.window + 1, 0) for e in self.episodes)

    def subset(self, episodes: Sequence[int]) -> RolloutDataset:
        """A dataset of some of the episodes (indices into :attr:`episodes`), e.g. for a split by episode."""
        other = object.__new__(RolloutDataset)
        other.__dict__.update(self.__dict__)
        other.episodes = [self.episodes[i] for i in episodes]
        return other

    def reading(self, clean: bool) -> RolloutDataset:
        """The same episodes, read with their clean (noise-free) signals or with the noisy ones."""
        other = self.subset(range(len(self.episodes)))
        other.field = "clean_signals" if clean else "signals"
        return other

    def windowed(self, window: int, signals: Sequence[str] | None = None) -> RolloutDataset:
        """The same episodes, read in windows of ``window`` steps of ``signals`` (default: the files' own).

        Example:
            >>> RolloutDataset("data/b2", window=10).windowed(20).window  # doctest: +SKIP
            20
        """
        other = self.subset(range(len(self.episodes)))
        other._read(window, signals)
        return other

    def jittered(self, seed: int | None) -> RolloutDataset:
        """The same episodes, each strided window end moved by a random offset within its stride.

        With a stride of ``s``, the ``k``-th window of an episode then ends at a step drawn uniformly from
        ``[first + k s, first + (k + 1) s)`` instead of at ``first + k s``: as many windows, but at every
        phase of a periodic gait. A gait whose period divides the stride shows every regular window the
        same phase (go1 trotting at 2.5 Hz repeats every 20 steps at 50 Hz: windows every 20 steps see it
        9 to 17 steps after a front-left touchdown, never at one). The offsets come from ``seed`` alone, so
        every call, split and reading (noisy or clean) of the same episode lengths places the same windows,
        and an episode cut shorter (``lead``) keeps the first of them; ``None`` places windows every stride
        exactly. Windows of the first ``reset_steps`` steps are not moved.

        Raises:
            ValueError: If ``seed`` is negative.

        Example:
            >>> ds.jittered(0).window_ends(60, first=9, stride=20)  # doctest: +SKIP
            array([21, 34, 49])
        """
        if seed is not None and seed < 0:
            raise ValueError(f"jitter is a seed >= 0 (or None: no jitter), got {seed}")
        other = self.subset(range(len(self.episodes)))
        other.jitter = seed
        return other

    def join(self, other: RolloutDataset) -> RolloutDataset:
        """A dataset of the episodes of both (e.g. two directories of one robot), read the same way.

        Raises:
            ValueError: If they hold other robots, signals or legs, were sampled at other rates, or are read
                with another window.

        Example:
            >>> both = RolloutDataset("data/b2-mpc").join(RolloutDataset("data/b2-mix"))  # doctest: +SKIP
        """
        if not np.isclose(self.meta.dt, other.meta.dt, rtol=1e-9, atol=0.0, equal_nan=True):
            every = [f"every {dt} s" if np.isfinite(dt) else "at an unrecorded rate" for dt in (
                self.meta.dt, other.meta.dt)]  # fmt: skip
            raise ValueError(
                f"cannot join {self.robot} datasets sampled {every[0]} and {every[1]}: a dataset has one "
                "sample rate (train robots at different rates, but each robot at one)"
            )
        mine, theirs = (_layout_key(self.meta), self.window, self.signals, self.field, self.jitter), (
            _layout_key(other.meta), other.window, other.signals, other.field, other.jitter,
        )  # fmt: skip
        if mine != theirs:
            raise ValueError(
                f"cannot join datasets of (robot, signals, legs), window, signals read, field, jitter {mine} "
                f"and {theirs}: one robot and one layout, read the same way"
            )
        joined = self.subset(range(len(self.episodes)))
        joined.episodes += other.episodes
        return joined

    def filter(self, **attrs: Any) -> RolloutDataset:
        """The episodes whose attributes equal the given ones, or one of them where a tuple or list is given.

        Floats compare with ``np.isclose``.

        Raises:
            ValueError: If no episode matches, naming the filter and the values the episodes have.

        Example:
            >>> ds.filter(gait="trot", friction=(1.0, 0.2))  # doctest: +SKIP
        """

        def matches(value: Any, wanted: Any) -> bool:
            if isinstance(wanted, list | tuple):
                return any(matches(value, w) for w in wanted)
            return bool(np.isclose(value, wanted)) if isinstance(wanted, float) else value == wanted

        keep = [
            i for i, e in enumerate(self.episodes) if all(matches(e.attrs[k], v) for k, v in attrs.items())
        ]
        if not keep:
            wanted = ", ".join(
                f"{k} in {tuple(v)}" if isinstance(v, list | tuple) else f"{k}={v!r}"
                for k, v in attrs.items()
            )
            present = "; ".join(
                f"{k} {', '.join(map(str, sorted({e.attrs[k] for e in self.episodes})))}" for k in attrs
            )
            raise ValueError(
                f"no episode matches {wanted}: the {len(self.episodes)} episodes have "
                f"{present if self.episodes else 'nothing'}"
            )
        return self.subset(keep)

    def split(self, fractions: Sequence[float] = (0.8, 0.1, 0.1), seed: int = 0) -> list[RolloutDataset]:
        """Split by episode, so that no window is in two parts (:func:`random_parts` of the episodes)."""
        return [self.subset(sorted(part)) for part in random_parts(len(self.episodes), fractions, seed)]

    def episode(
        self, index: int, signals: Sequence[str] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Episode ``index``: its signals ``(T, D)`` (the dataset's, or ``signals``) and its contacts."""
        return self._episode_arrays(self.episodes[index], self.signals if signals is None else signals)

    def read(self, index: int, fields: Sequence[str]) -> dict[str, NDArray]:
        """Raw arrays of episode ``index`` (any of :data:`~pi_gym.datasets.format.STEP_FIELDS`)."""
        return read_episode(self.episodes[index], fields)

    def _episode_arrays(
        self, episode: EpisodeInfo, signals: Sequence[str] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        slices = self.file_layout.slices()
        columns = np.concatenate(
            [np.arange(slices[s].start, slices[s].stop) for s in signals or self.signals]
        )
        arrays = read_episode(episode, (self.field, "contact"))
        return np.asarray(arrays[self.field], dtype=np.float64)[:, columns], arrays["contact"].astype(bool)

    def window_ends(
        self, steps: int, first: int | None = None, stride: int = 1, reset_steps: int = 0
    ) -> NDArray[np.intp]:
        """Steps at which the windows of an episode of ``steps`` steps end, in order.

        Args:
            steps: Steps of the episode.
            first: Step at which the first window ends (default ``w - 1``, the first window of real history).
            stride: Steps between the ends of consecutive windows (each moved within its stride if the
                dataset is :meth:`jittered`).
            reset_steps: Also end a window at each of the first ``reset_steps`` steps (the padded windows
                right after a reset), whatever ``first`` and ``stride``.

        Example:
            >>> ds.window_ends(40, stride=10, reset_steps=3)  # window 10  # doctest: +SKIP
            array([ 0,  1,  2,  9, 19, 29, 39])
        """
        first = self.window - 1 if first is None else first
        if first < 0 or stride < 1 or reset_steps < 0:
            raise ValueError(
                f"windows end at first >= 0 every stride >= 1 steps, plus the first reset_steps >= 0 steps; "
                f"got first={first}, stride={stride}, reset_steps={reset_steps}"
            )
        ends = np.arange(first, steps, stride)
        if self.jitter is not None:  # the k-th offset is the k-th draw whatever the episode's length
            ends += (np.random.default_rng(self.jitter).random(len(ends)) * stride).astype(np.intp)
            ends = ends[ends < steps]
        return np.union1d(np.arange(min(reset_steps, steps)), ends)

    def labelled_steps(
        self, steps: int, first: int | None = None, stride: int = 1, reset_steps: int = 0, lead: int = 0
    ) -> NDArray[np.intp]:
        """Steps of an episode of ``steps`` steps labelled by windows that end ``lead`` steps after them.

        Those of :meth:`window_ends` (same arguments) that leave ``lead`` later steps in the episode.

        Raises:
            ValueError: If ``lead`` < 0, or as :meth:`window_ends`.

        Example:
            >>> ds.labelled_steps(40, stride=10, reset_steps=3, lead=5)  # window 10  # doctest: +SKIP
            array([ 0,  1,  2,  9, 19, 29])
        """
        if lead < 0:
            raise ValueError(f"lead is the steps a window ends after its labelled step, >= 0; got {lead}")
        return self.window_ends(max(steps - lead, 0), first, stride, reset_steps)

    def _at_window_ends(
        self,
        first: int | None,
        stride: int,
        reset_steps: int,
        transform: Callable[[NDArray[np.float64]], NDArray],
        lead: int = 0,
        owned: Owned | None = None,
    ) -> tuple[NDArray, NDArray[np.bool_]]:
        """The windows of :meth:`window_ends`, each episode's ``(n, D, w)`` transformed.

        Returns the transformed windows of all episodes, concatenated, and the contacts ``(N, 4)`` at the
        labelled steps (:meth:`labelled_steps`): their ends, or ``lead`` steps before them. With ``owned``,
        only the windows of the labelled steps it marks are read and transformed (none: an empty array).
        """
        if not self.episodes:
            raise ValueError("this dataset has no episode")
        xs, ys, probe = [], [], None
        for episode in self.episodes:
            labelled = self.labelled_steps(episode.steps, first, stride, reset_steps, lead)
            if len(labelled):
                x, contact = self._episode_arrays(episode)
                windows = stream_windows(x, self.window)
                if owned is not None:
                    probe = windows[labelled[:1] + lead]  # to shape the result if no window is owned
                    labelled = labelled[owned(episode, labelled)]
                    if not len(labelled):
                        continue
                xs.append(transform(windows[labelled + lead]))
                ys.append(contact[labelled])
        if probe is not None and not xs:
            return transform(probe)[:0], np.zeros((0, len(self.layout.morphology.legs)), bool)
        if not xs:
            raise ValueError(
                f"no episode of this dataset is long enough for a window ending at step "
                f"{self.window - 1 if first is None else first} (the longest has "
                f"{max(e.steps for e in self.episodes)} steps)"
            )
        return np.concatenate(xs), np.concatenate(ys)

    def raw_windows(
        self,
        first: int | None = None,
        stride: int = 1,
        reset_steps: int = 0,
        lead: int = 0,
        owned: Owned | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Raw windows ``(N, w, D)`` float32 (oldest step first) and the contacts ``(N, 4)`` at their end.

        Args:
            first: Step of each episode at which the first window ends (default ``w - 1``); give the same
                ``first`` to datasets of different windows to get the same labelled samples.
            stride: Steps between the ends of consecutive windows.
            reset_steps: Also the windows ending at each of the first ``reset_steps`` steps of an episode
                (padded as after a reset, see :func:`stream_windows`).
            lead: Label each window ``lead`` steps before its end instead (the window also sees that many
                later samples, as an offline labeller may): ``first``, ``stride`` and ``reset_steps`` then
                place the labelled steps, so the same arguments label the same steps whatever ``lead``,
                except the last ``lead`` steps of an episode.
            owned: Read only the windows of the labelled steps that ``owned(episode, steps)`` marks (a
                bool per step), e.g. a part of a split by window; the others are never built.

        Example:
            >>> x, contact = ds.raw_windows(stride=10, lead=3)  # doctest: +SKIP
            >>> # contact[i]: the feet 3 steps before the last step of x[i]
        """
        return self._at_window_ends(
            first, stride, reset_steps, lambda w: w.transpose(0, 2, 1).astype(np.float32), lead, owned
        )

    def pi_windows(
        self,
        bounds: Bounds,
        first: int | None = None,
        stride: int = 1,
        reset_steps: int = 0,
        lead: int = 0,
        owned: Owned | None = None,
    ) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """PI tiles of windows ``(N, n_tiles, 3, 2w, 2w)`` (see :func:`pi_tiles`) and the contacts ``(N, 4)``.

        The same windows as :meth:`raw_windows` with the same arguments; each is encoded as an env wrapper
        would have encoded it at that step, from the reset at the episode's first sample on.
        """
        groups = bounds.groups(self.layout)

        def encode(windows: NDArray[np.float64]) -> NDArray[np.uint8]:
            return pi_tiles(_encode_windows(groups, windows), self.layout)

        return self._at_window_ends(first, stride, reset_steps, encode, lead, owned)

    def samples(
        self, first: int | None = None, stride: int = 1, reset_steps: int = 0, owned: Owned | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Sample vectors ``(N, D)`` and contacts ``(N, 4)`` where the windows of :meth:`raw_windows` end."""
        return self._at_window_ends(first, stride, reset_steps, lambda w: w[:, :, -1], owned=owned)

    def pi_batches(
        self, bounds: Bounds, batch_size: int = 256, shuffle: bool = False, seed: int = 0
    ) -> Iterator[dict[str, NDArray]]:
        """Batches of PI windows: ``{"images": {signal: (B, 3, H, W)}, "contact": (B, 4), "state": (B,)}``.

        Episodes are streamed through the PI encoder (the window at step ``t`` holds steps ``t - w + 1 ..
        t``), so the images equal those an env wrapper would have produced. With ``shuffle``, episodes come in
        a random order and each batch mixes windows of several episodes.
        """
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(self.episodes)) if shuffle else np.arange(len(self.episodes))
        groups = bounds.groups(self.layout)
        pending: list[tuple[dict[str, NDArray], NDArray]] = []
        count = 0
        for i in order:
            if self.episodes[i].steps < self.window:
                continue
            x, contact = self._episode_arrays(self.episodes[i])
            images = _encode_windows(groups, stream_windows(x, self.window)[self.window - 1 :])
            pending.append((images, contact[self.window - 1 :]))
            count += len(contact) - self.window + 1
            while count >= batch_size:
                batch, pending, count = _take(pending, batch_size, rng if shuffle else None)
                yield batch
        if count:
            yield _take(pending, count, rng if shuffle else None)[0]


def stream_windows(x: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """The window a PI encoder holds at every step of a stream of samples ``(T, D)`` that starts with a reset.

    Window ``t`` (a view, ``(T, D, w)``, oldest sample first) holds samples ``t - w + 1 .. t``; the slots
    before sample 0 hold sample 0, as :meth:`~pi_gym.encoding.PIEncoder.reset` fills the history when an
    env wrapper resets. Encoding window ``t`` from scratch therefore gives the images the wrapper shows at
    step ``t`` (tested against ``PIObservation``).

    Example:
        >>> stream_windows(np.arange(4.0)[:, None], 3)[:, 0]
        array([[0., 0., 0.],
               [0., 0., 1.],
               [0., 1., 2.],
               [1., 2., 3.]])
    """
    padded = np.concatenate([np.repeat(x[:1], window - 1, axis=0), x])
    return np.lib.stride_tricks.sliding_window_view(padded, window, axis=0)


def _layout_key(meta: ShardMeta) -> tuple:
    """What the shards of one dataset share: robot, signals and the legs' placement (what the images show)."""
    return meta.robot, meta.layout.signals, meta.morphology.placement


def _encode_windows(groups: list, windows: NDArray[np.float64]) -> dict[str, NDArray[np.uint8]]:
    """PIs of windows ``(N, D, w)``, encoded as one batch of ``N`` streams."""
    window = windows.shape[-1]
    encoder = PIEncoder(groups, window, len(windows))
    out = encoder.reset(np.ascontiguousarray(windows[:, :, 0]))
    for k in range(1, window):
        out = encoder.push(np.ascontiguousarray(windows[:, :, k]))
    return out


def _take(pending: list, n: int, rng: np.random.Generator | None) -> tuple[dict[str, NDArray], list, int]:
    names = list(pending[0][0])
    images = {s: np.concatenate([p[0][s] for p in pending]) for s in names}
    contact = np.concatenate([p[1] for p in pending])
    if rng is not None:
        perm = rng.permutation(len(contact))
        images, contact = {s: v[perm] for s, v in images.items()}, contact[perm]
    batch = {
        "images": {s: v[:n] for s, v in images.items()},
        "contact": contact[:n],
        "state": contact_state(contact[:n]),
    }
    rest = [({s: v[n:] for s, v in images.items()}, contact[n:])] if len(contact) > n else []
    return batch, rest, len(contact) - n
