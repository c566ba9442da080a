"""Rollout datasets: the HDF5 shard format, and a reader of PI and raw windows with contact labels.

One file per shard (``shard-00000.h5``), episodes as groups (``/episodes/00000``); per step the noisy and the
clean signal vectors, contact labels, contact forces, feet speeds and the command; per episode the robot,
terrain, gait, friction, seed, time step and encoding version. ``docs/datasets.md`` describes every field.
Windows never cross episode boundaries: a window ends at step ``t >= w - 1`` of one episode.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from ..bounds import Bounds
from ..encoding import ENCODING_VERSION, PIEncoder
from ..morphology import Leg, Morphology
from ..signals import SIGNALS, Layout, check_signals

FORMAT = "pi-gym rollouts"
FORMAT_VERSION = 1
STEP_FIELDS = ("signals", "clean_signals", "contact", "contact_force", "foot_speed", "command")
"""Per-step datasets of an episode group."""


def contact_state(contact: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The 16-class contact state of per-leg contacts ``(..., 4)`` in leg order LF, RF, LH, RH.

    ``state = 8 LF + 4 RF + 2 LH + RH``: bit 3 is the left front foot.

    Example:
        >>> int(contact_state(np.array([True, False, False, True])))
        9
    """
    contact = np.asarray(contact, dtype=np.int64)
    return contact @ (1 << np.arange(contact.shape[-1] - 1, -1, -1))


def tile_names(layout: Layout) -> list[str]:
    """Names of the PI tiles of ``layout``, in model input order: ``joint_pos/LF``, ..., ``base_ang_vel``."""
    return [
        f"{s}/{leg.name}" if SIGNALS[s].per_leg else s
        for s in layout.signals
        for leg in (layout.morphology.legs if SIGNALS[s].per_leg else [None])
    ]


def pi_tiles(images: Mapping[str, NDArray[np.uint8]], layout: Layout) -> NDArray[np.uint8]:
    """Split leg grids into per-leg images: ``{signal: (..., 3, H, W)}`` -> ``(..., N, 3, 2w, 2w)``.

    The tiles follow :func:`tile_names`: for each leg signal one tile per leg (cut from the leg's grid
    cell), then one per trunk signal.

    Example:
        >>> import gymnasium as gym, pi_gym
        >>> env = pi_gym.PIObservation(gym.make("Ant-v5"))
        >>> pi_tiles(env.reset(seed=0)[0], env.layout).shape
        (18, 3, 20, 20)
    """
    tiles = []
    for s in layout.signals:
        image = images[s]
        if not SIGNALS[s].per_leg:
            tiles.append(image)
            continue
        size = image.shape[-1] // layout.morphology.grid[1]
        for leg in layout.morphology.legs:
            r, c = leg.cell
            tiles.append(image[..., r * size : (r + 1) * size, c * size : (c + 1) * size])
    return np.stack(tiles, axis=-4)


def write_shard(path: str | Path, episodes: Sequence[dict[str, Any]], meta: dict[str, Any]) -> Path:
    """Write episodes to ``path`` atomically: a ``.partial`` file first, renamed when complete.

    Args:
        path: The shard file.
        episodes: Each a dict with the arrays of :data:`STEP_FIELDS` and an ``attrs`` dict.
        meta: File attributes (robot, feature names, legs, dt).
    """
    path = Path(path)
    partial = path.with_suffix(path.suffix + ".partial")
    with h5py.File(partial, "w") as f:
        f.attrs.update(
            {"format": FORMAT, "format_version": FORMAT_VERSION, "encoding_version": ENCODING_VERSION}
        )
        for key, value in meta.items():
            f.attrs[key] = json.dumps(value) if isinstance(value, list | dict | tuple) else value
        group = f.create_group("episodes")
        for i, episode in enumerate(episodes):
            g = group.create_group(f"{i:05d}")
            for field in STEP_FIELDS:
                g.create_dataset(field, data=episode[field], compression="lzf")
            g.attrs.update(episode["attrs"])
    partial.replace(path)
    return path


def _open(path: Path) -> h5py.File:
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ValueError(f"{path} is not a readable HDF5 shard (truncated or corrupt?): {err}") from None
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise ValueError(f"{path} is not a pi-gym rollout shard (format attribute {f.attrs.get('format')!r})")
    return f


def check_shard(path: str | Path) -> int:
    """Open a shard and read every dataset; return its number of steps.

    Raises:
        ValueError: If the file is truncated, corrupt or not a shard; the message names the file.
    """
    path = Path(path)
    with _open(path) as f:
        try:
            steps = 0
            for g in f["episodes"].values():
                for field in STEP_FIELDS:
                    g[field][-1:]  # reads the last chunk: fails on a truncated file
                steps += int(g["signals"].shape[0])
            return steps
        except (OSError, KeyError) as err:
            raise ValueError(f"{path}: unreadable episode data ({err})") from None


@dataclass(frozen=True)
class Episode:
    """Where one episode lives, and its attributes."""

    shard: Path
    key: str
    attrs: dict[str, Any]
    steps: int


class RolloutDataset:
    """The episodes of a directory of shards, read as windows with contact labels.

    Args:
        root: A directory of ``shard-*.h5`` files, or a list of shard paths.
        window: Window length ``w``.
        signals: Which signals to read (default: every signal of the files).
        clean: Read the clean signals instead of the noisy ones.
        skip_corrupt: Skip unreadable shards (listed in :attr:`skipped`) instead of raising.

    Example:
        >>> ds = RolloutDataset("data/b2", window=10)  # doctest: +SKIP
        >>> for batch in ds.pi_batches(bounds, batch_size=64):  # doctest: +SKIP
        ...     images, states = batch["images"], batch["state"]
    """

    def __init__(
        self,
        root: str | Path | Sequence[str | Path],
        window: int = 10,
        signals: Sequence[str] | None = None,
        *,
        clean: bool = False,
        skip_corrupt: bool = False,
    ) -> None:
        paths = (
            sorted(Path(root).glob("shard-*.h5")) if isinstance(root, str | Path) else [Path(p) for p in root]
        )
        if not paths:
            raise ValueError(f"no shard-*.h5 files in {root}")
        if window < 3:
            raise ValueError(f"window must be >= 3, got {window}")
        self.window, self.field = int(window), "clean_signals" if clean else "signals"
        self.skipped: list[tuple[Path, str]] = []
        self.episodes: list[Episode] = []
        meta = None
        for path in paths:
            try:
                with _open(path) as f:
                    file_meta = {k: f.attrs[k] for k in ("robot", "feature_names", "legs", "grid", "signals")}
                    for key, g in f["episodes"].items():
                        self.episodes.append(Episode(path, key, dict(g.attrs), int(g["signals"].shape[0])))
            except (ValueError, OSError, KeyError) as err:
                if not skip_corrupt:
                    raise ValueError(f"{path}: {err}") from None
                self.skipped.append((path, str(err)))
                continue
            if meta is not None and file_meta["feature_names"] != meta["feature_names"]:
                raise ValueError(
                    f"{path} has other signals than the shards before it; one dataset, one layout"
                )
            meta = file_meta
        self.robot = str(meta["robot"])
        self.file_signals = tuple(json.loads(meta["signals"]))
        self.legs = json.loads(meta["legs"])
        morphology = Morphology(
            "base", tuple(Leg(n, tuple(c)) for n, c in self.legs), tuple(json.loads(meta["grid"]))
        )
        self.file_layout = Layout(self.file_signals, morphology)
        self.signals = check_signals(signals) if signals is not None else self.file_signals
        missing = sorted(set(self.signals) - set(self.file_signals))
        if missing:
            raise ValueError(f"signals {missing} are not in the dataset, which has {list(self.file_signals)}")
        self.layout = Layout(self.signals, morphology)

    def __len__(self) -> int:
        """Number of windows."""
        return sum(max(e.steps - self.window + 1, 0) for e in self.episodes)

    def subset(self, episodes: Sequence[int]) -> RolloutDataset:
        """A dataset of some of the episodes (indices into :attr:`episodes`), e.g. for a split by episode."""
        other = object.__new__(RolloutDataset)
        other.__dict__.update(self.__dict__)
        other.episodes = [self.episodes[i] for i in episodes]
        return other

    def filter(self, **attrs: Any) -> RolloutDataset:
        """The episodes whose attributes equal the given ones, or one of them where a tuple or list is given.

        Example: ``filter(gait="trot", friction=(1.0, 0.2))``; floats compare with ``np.isclose``.
        """

        def matches(value: Any, wanted: Any) -> bool:
            if isinstance(wanted, list | tuple):
                return any(matches(value, w) for w in wanted)
            return bool(np.isclose(value, wanted)) if isinstance(wanted, float) else value == wanted

        keep = [
            i for i, e in enumerate(self.episodes) if all(matches(e.attrs[k], v) for k, v in attrs.items())
        ]
        return self.subset(keep)

    def split(self, fractions: Sequence[float] = (0.8, 0.1, 0.1), seed: int = 0) -> list[RolloutDataset]:
        """Split by episode, so that no window is in two parts."""
        order = np.random.default_rng(seed).permutation(len(self.episodes))
        bounds = np.round(np.cumsum([0, *fractions]) / sum(fractions) * len(order)).astype(int)
        return [self.subset(sorted(order[a:b])) for a, b in itertools.pairwise(bounds)]

    def episode(
        self, index: int, signals: Sequence[str] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Episode ``index``: its signals ``(T, D)`` (the dataset's, or ``signals``) and its contacts."""
        return self._episode_arrays(self.episodes[index], self.signals if signals is None else signals)

    def _episode_arrays(
        self, episode: Episode, signals: Sequence[str] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        slices = self.file_layout.slices()
        columns = np.concatenate(
            [np.arange(slices[s].start, slices[s].stop) for s in signals or self.signals]
        )
        with _open(episode.shard) as f:
            g = f["episodes"][episode.key]
            return np.asarray(g[self.field][:], dtype=np.float64)[:, columns], np.asarray(
                g["contact"][:], bool
            )

    def _window_ends(self, steps: int, first: int | None, stride: int) -> NDArray[np.intp]:
        """Steps at which the windows of an episode of ``steps`` steps end."""
        first = self.window - 1 if first is None else first
        if first < self.window - 1 or stride < 1:
            raise ValueError(
                f"windows end at first >= window - 1 = {self.window - 1} every stride >= 1 steps, "
                f"got first={first}, stride={stride}"
            )
        return np.arange(first, steps, stride)

    def _at_window_ends(
        self, first: int | None, stride: int, transform: Callable[[NDArray[np.float64]], NDArray]
    ) -> tuple[NDArray, NDArray[np.bool_]]:
        """Windows ending every ``stride`` steps from ``first``, each episode's ``(n, D, w)`` transformed.

        Returns the transformed windows of all episodes, concatenated, and the contacts ``(N, 4)`` at their
        ends.
        """
        xs, ys = [], []
        for episode in self.episodes:
            x, contact = self._episode_arrays(episode)
            ends = self._window_ends(len(x), first, stride)
            if len(ends):
                windows = np.lib.stride_tricks.sliding_window_view(x, self.window, axis=0)
                xs.append(transform(windows[ends - self.window + 1]))
                ys.append(contact[ends])
        if not xs:
            raise ValueError(f"no episode of this dataset is long enough for windows ending at step {first}")
        return np.concatenate(xs), np.concatenate(ys)

    def raw_windows(
        self, first: int | None = None, stride: int = 1
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Raw windows ``(N, w, D)`` float32 (oldest step first) and the contacts ``(N, 4)`` at their end.

        Args:
            first: Step of each episode at which the first window ends (default ``w - 1``); give the same
                ``first`` to datasets of different windows to get the same labelled samples.
            stride: Steps between the ends of consecutive windows.
        """
        return self._at_window_ends(first, stride, lambda w: w.transpose(0, 2, 1).astype(np.float32))

    def pi_windows(
        self, bounds: Bounds, first: int | None = None, stride: int = 1
    ) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
        """PI tiles of windows ``(N, n_tiles, 3, 2w, 2w)`` (see :func:`pi_tiles`) and the contacts ``(N, 4)``.

        The same windows as :meth:`raw_windows` with the same ``first`` and ``stride``; each is encoded as an
        env wrapper would have encoded it at that step.
        """
        groups = bounds.groups(self.layout)
        return self._at_window_ends(
            first, stride, lambda w: pi_tiles(_encode_windows(groups, w), self.layout)
        )

    def samples(
        self, first: int | None = None, stride: int = 1
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Sample vectors ``(N, D)`` and contacts ``(N, 4)`` where the windows of :meth:`raw_windows` end."""
        return self._at_window_ends(first, stride, lambda w: w[:, :, -1])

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
            x, contact = self._episode_arrays(self.episodes[i])
            if len(x) < self.window:
                continue
            windows = np.lib.stride_tricks.sliding_window_view(x, self.window, axis=0)
            images = _encode_windows(groups, windows)
            pending.append((images, contact[self.window - 1 :]))
            count += len(contact) - self.window + 1
            while count >= batch_size:
                batch, pending, count = _take(pending, batch_size, rng if shuffle else None)
                yield batch
        if count:
            yield _take(pending, count, rng if shuffle else None)[0]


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


def statistics(dataset: RolloutDataset, slip_speed: float = 0.1) -> list[dict[str, Any]]:
    """Contact statistics per (gait, friction): duty factor per leg and how often a foot in contact slips.

    A foot slips when it is in contact and moves faster than ``slip_speed`` m/s horizontally.
    """
    rows: dict[tuple, dict[str, Any]] = {}
    for episode in dataset.episodes:
        with _open(episode.shard) as f:
            g = f["episodes"][episode.key]
            contact, speed = np.asarray(g["contact"][:], bool), np.asarray(g["foot_speed"][:])
        key = (episode.attrs["gait"], float(episode.attrs["friction"]))
        row = rows.setdefault(
            key,
            {
                "steps": 0,
                "contact": np.zeros(contact.shape[1]),
                "slip": 0,
                "episodes": 0,
                "falls": 0,
                "terrains": set(),
            },
        )
        row["steps"] += len(contact)
        row["contact"] += contact.sum(axis=0)
        row["slip"] += int((contact & (speed > slip_speed)).sum())
        row["episodes"] += 1
        row["falls"] += int(bool(episode.attrs["fell"]))
        row["terrains"].add(str(episode.attrs["terrain"]))
    out = []
    for (gait, friction), row in sorted(rows.items()):
        duty = row["contact"] / max(row["steps"], 1)
        out.append(
            {
                "gait": gait,
                "friction": friction,
                "episodes": row["episodes"],
                "falls": row["falls"],
                "steps": row["steps"],
                "terrains": sorted(row["terrains"]),
                "duty_factor": duty.round(3).tolist(),
                "duty_factor_mean": float(duty.mean()),
                "slip_fraction": row["slip"] / max(row["contact"].sum(), 1),
            }
        )
    return out
