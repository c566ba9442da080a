"""The rollout shard format: the one module that writes, checks and opens pi-gym's HDF5 shards.

A dataset is a directory of shards ``shard-00000.h5``, ``shard-00001.h5``, ...; a shard holds episodes as
groups ``/episodes/00000``, ... with the per-step datasets of :data:`STEP_FIELDS`, the per-episode attributes
of :data:`EPISODE_ATTRS`, and file attributes that :class:`ShardMeta` reads and writes. ``docs/datasets.md``
describes every field. A shard is written to a ``.partial`` file and renamed when complete, so a finished
shard is never half written. Every reader goes through :func:`read_index`, :func:`read_episode` or
:func:`check_shard`, which refuse a truncated or corrupt file, a file that is not a shard and a shard of
another :data:`FORMAT_VERSION` with a :class:`ShardError` that names the file and says what is wrong.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from ..encoding import ENCODING_VERSION
from ..morphology import Morphology
from ..signals import Layout

FORMAT = "pi-gym rollouts"
"""The ``format`` file attribute of every shard."""

FORMAT_VERSION = 2
"""Version of this layout. 2 added the ``morphology`` (was ``legs`` and ``grid``), ``controller``,
``collection`` (was ``config``) and ``source`` file attributes."""

STEP_FIELDS = ("signals", "clean_signals", "contact", "contact_force", "foot_speed", "command")
"""Per-step datasets of an episode group, each ``(T, ...)``."""

EPISODE_ATTRS = ("robot", "terrain", "gait", "friction", "seed", "dt", "encoding_version", "fell", "steps")
"""Attributes every episode group has (collected episodes add ``command``, imported ones ``source``)."""

UPGRADABLE = (1,)
"""Format versions :func:`upgrade_shard` brings to :data:`FORMAT_VERSION`."""

SHARD_GLOB = "shard-[0-9][0-9][0-9][0-9][0-9].h5"
"""File names of the shards of a dataset directory (``shard-00000.h5``, ...; not ``shard-backup.h5``)."""


class ShardError(ValueError):
    """A shard that cannot be used: truncated, corrupt, not a shard, or of another format version.

    Attributes:
        path: The file.
        reason: What is wrong with it, without the path.

    Example:
        >>> err = ShardError("data/shard-00001.h5", "truncated")
        >>> str(err), err.reason
        ('data/shard-00001.h5: truncated', 'truncated')
    """

    def __init__(self, path: str | Path, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = Path(path), reason


class NotAShardError(ShardError):
    """A file named like a shard that pi-gym did not write (another format, or no shard's attributes)."""


class ShardVersionError(ShardError):
    """A shard of another :data:`FORMAT_VERSION` (its version in :attr:`version`)."""

    def __init__(self, path: str | Path, version: int) -> None:
        fix = (
            f"upgrade its directory in place with pi_gym.datasets.upgrade({str(Path(path).parent)!r}) (only "
            "file attributes change), or collect it again"
            if version in UPGRADABLE
            else "collect the dataset again with this pi-gym (`pi-gym collect`), or read it with the pi-gym "
            "that wrote it"
        )
        super().__init__(
            path,
            f"shard of format version {version}; this pi-gym reads format version {FORMAT_VERSION}: {fix}",
        )
        self.version = version


def shard_name(index: int) -> str:
    """File name of shard ``index``.

    Example:
        >>> shard_name(1)
        'shard-00001.h5'
    """
    return f"shard-{index:05d}.h5"


def shard_index(path: str | Path) -> int:
    """Index of a shard file from its name (``shard-00001.h5`` -> 1)."""
    return int(Path(path).name.removesuffix(".h5").split("-")[1])


def shard_paths(root: str | Path) -> list[Path]:
    """The shards of a dataset directory, in index order.

    Raises:
        ValueError: If ``root`` is not a directory or holds no shard.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"dataset directory {root} does not exist (write one with `pi-gym collect`)")
    paths = sorted(root.glob(SHARD_GLOB))
    if not paths:
        raise ValueError(f"no shard-NNNNN.h5 files in {root}")
    return paths


@dataclass(frozen=True)
class ShardMeta:
    """What every episode of a shard shares: robot, layout of the signal vectors, time step, provenance.

    Args:
        robot: Robot name.
        layout: Signals and morphology of the ``signals`` and ``clean_signals`` columns.
        dt: Seconds per step (NaN where unknown).
        controller: Name of the controller that walked the episodes (``"reference"``: the gaits of
            :mod:`pi_gym.envs.gaits`).
        controller_settings: Its settings, as given to it.
        collection: The collection settings (:class:`~pi_gym.datasets.collect.CollectConfig` as a dict),
            or None for data that was not collected by pi-gym.
        source: Where the data comes from.
        software: Versions of the software that wrote the episodes (in pi-gym's collections,
            :func:`~pi_gym.datasets.collect.software_versions`), or None where not recorded (imported data,
            shards written before pi-gym recorded it). The same settings give the same episodes only with the
            same software.
        format_version: The version the shard was written in (always :data:`FORMAT_VERSION` when writing).
        encoding_version: The PI encoding version of the pi-gym that wrote it.

    Example:
        >>> from pi_gym.morphology import Leg
        >>> legs = Morphology("pelvis", (Leg("L", (0, 0)), Leg("R", (0, 1))), grid=(1, 2))
        >>> meta = ShardMeta("biped", Layout(("joint_pos", "base_ang_vel"), legs), dt=0.02)
        >>> ShardMeta.from_attrs("shard-00000.h5", meta.to_attrs()) == meta
        True
    """

    robot: str
    layout: Layout
    dt: float
    controller: str = "reference"
    controller_settings: Mapping[str, Any] = field(default_factory=dict)
    collection: Mapping[str, Any] | None = None
    source: str = "pi-gym collect"
    software: Mapping[str, str] | None = None
    format_version: int = FORMAT_VERSION
    encoding_version: int = ENCODING_VERSION

    @property
    def morphology(self) -> Morphology:
        """Legs and grid of the signal vectors."""
        return self.layout.morphology

    def to_attrs(self) -> dict[str, Any]:
        """HDF5 file attributes (nested values as JSON)."""
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "encoding_version": self.encoding_version,
            "robot": self.robot,
            "signals": json.dumps(list(self.layout.signals)),
            "feature_names": json.dumps(list(self.layout.feature_names)),
            "morphology": json.dumps(self.morphology.to_dict()),
            "dt": float(self.dt),
            "controller": json.dumps({"name": self.controller, "settings": dict(self.controller_settings)}),
            "collection": json.dumps(None if self.collection is None else dict(self.collection)),
            "source": self.source,
            "software": json.dumps(None if self.software is None else dict(self.software)),
        }

    @classmethod
    def from_attrs(cls, path: str | Path, attrs: Mapping[str, Any]) -> ShardMeta:
        """Read the file attributes of shard ``path``.

        Raises:
            ShardError: If the file is not a pi-gym shard, is of another format version or lacks an attribute.
        """
        if attrs.get("format") != FORMAT:
            found = attrs.get("format")
            raise NotAShardError(path, f"not a pi-gym rollout shard (format attribute {found!r})")
        version = int(attrs.get("format_version", -1))
        if version != FORMAT_VERSION:
            raise ShardVersionError(path, version)
        try:
            controller = json.loads(attrs["controller"])
            morphology = Morphology.from_dict(json.loads(attrs["morphology"]))
            layout = Layout(tuple(json.loads(attrs["signals"])), morphology)
            return cls(
                robot=str(attrs["robot"]),
                layout=layout,
                dt=float(attrs["dt"]),
                controller=controller["name"],
                controller_settings=controller["settings"],
                collection=json.loads(attrs["collection"]),
                source=str(attrs["source"]),
                software=json.loads(attrs.get("software", "null")),
                format_version=version,
                encoding_version=int(attrs["encoding_version"]),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise NotAShardError(path, f"missing or malformed file attribute ({err!r})") from None


def write_shard(path: str | Path, episodes: Sequence[Mapping[str, Any]], meta: ShardMeta) -> Path:
    """Write episodes to the shard ``path`` atomically: a ``.partial`` file first, renamed when complete.

    Args:
        path: The shard file.
        episodes: Each a mapping with the arrays of :data:`STEP_FIELDS` (equal lengths ``T``) and an ``attrs``
            mapping with at least :data:`EPISODE_ATTRS` (``steps`` equal to ``T``).
        meta: What the episodes share.

    Raises:
        ValueError: If an episode lacks a field or an attribute, or its arrays disagree in length or with the
            layout.
    """
    path = Path(path)
    for i, episode in enumerate(episodes):
        _check_episode(i, episode, meta.layout)
    partial = path.with_suffix(path.suffix + ".partial")
    with h5py.File(partial, "w") as f:
        f.attrs.update(meta.to_attrs())
        group = f.create_group("episodes")
        for i, episode in enumerate(episodes):
            g = group.create_group(f"{i:05d}")
            for name in STEP_FIELDS:
                g.create_dataset(name, data=episode[name], compression="lzf")
            g.attrs.update(episode["attrs"])
    partial.replace(path)
    return path


def _check_episode(index: int, episode: Mapping[str, Any], layout: Layout) -> None:
    missing = [k for k in (*STEP_FIELDS, "attrs") if k not in episode]
    missing += [f"attrs[{k!r}]" for k in EPISODE_ATTRS if k not in episode.get("attrs", {})]
    if missing:
        raise ValueError(f"episode {index} lacks {missing}; expected {[*STEP_FIELDS, 'attrs']}")
    lengths = {k: len(episode[k]) for k in STEP_FIELDS}
    if len(set(lengths.values())) != 1 or episode["attrs"]["steps"] != lengths["signals"]:
        raise ValueError(
            f"episode {index}: steps {episode['attrs']['steps']} and field lengths {lengths} differ"
        )
    width = np.shape(episode["signals"])[1:]
    if width != (layout.size,):
        raise ValueError(
            f"episode {index}: signals of shape (T, {width}), the layout has {layout.size} columns"
        )


@contextlib.contextmanager
def _open(path: str | Path) -> Iterator[tuple[h5py.File, ShardMeta]]:
    """The open file and its metadata; HDF5 errors while reading it become a :class:`ShardError`."""
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ShardError(path, f"not a readable HDF5 file (truncated or corrupt?): {err}") from None
    with f:
        try:
            meta = ShardMeta.from_attrs(path, f.attrs)
        except OSError as err:
            raise ShardError(path, f"unreadable file attributes (truncated or corrupt?): {err}") from None
        try:
            yield f, meta
        except (OSError, KeyError, RuntimeError) as err:
            raise ShardError(path, f"unreadable episode data (truncated or corrupt?): {err}") from None


@dataclass(frozen=True)
class EpisodeInfo:
    """Where one episode lives and its attributes; its arrays are read by :func:`read_episode`.

    Example:
        >>> EpisodeInfo(Path("data/shard-00000.h5"), "00003", {"gait": "trot"}, steps=1000).attrs["gait"]
        'trot'
    """

    shard: Path
    key: str
    attrs: dict[str, Any]
    steps: int


def read_index(path: str | Path) -> tuple[ShardMeta, list[EpisodeInfo]]:
    """The metadata of shard ``path`` and its episodes (attributes and lengths; no arrays are read).

    Raises:
        ShardError: If the shard cannot be used.
    """
    with _open(path) as (f, meta):
        episodes = [
            EpisodeInfo(
                Path(path), key, {k: _python(v) for k, v in g.attrs.items()}, int(g["signals"].shape[0])
            )
            for key, g in _episode_groups(f)
        ]
    return meta, episodes


def read_episode(episode: EpisodeInfo, fields: Sequence[str] = STEP_FIELDS) -> dict[str, NDArray]:
    """The arrays ``fields`` of one episode.

    Raises:
        ShardError: If the shard cannot be read.
    """
    with _open(episode.shard) as (f, _):
        g = f["episodes"][episode.key]
        return {name: g[name][:] for name in fields}


def check_shard(path: str | Path) -> tuple[ShardMeta, int]:
    """Open a shard and read the last chunk of every dataset; return its metadata and number of steps.

    Raises:
        ShardError: If the shard cannot be used.
    """
    with _open(path) as (f, meta):
        steps = 0
        for _, g in _episode_groups(f):
            for name in STEP_FIELDS:
                g[name][-1:]  # reads the last chunk: fails on a truncated file
            steps += int(g["signals"].shape[0])
    return meta, steps


def _episode_groups(f: h5py.File) -> Iterator[tuple[str, h5py.Group]]:
    """Every episode group of an open shard by key, opened one by one: one that cannot be raises ``KeyError``.

    (h5py's ``items()`` gives None for an object it cannot open.)
    """
    episodes = f["episodes"]
    for key in episodes:
        yield key, episodes[key]


def _python(value: Any) -> Any:
    """An HDF5 attribute as a plain Python value (NumPy scalars to int, float, bool; arrays to lists)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value.item() if isinstance(value, np.generic) else value


def upgrade_shard(path: str | Path) -> bool:
    """Bring a shard of an older format version (:data:`UPGRADABLE`) to :data:`FORMAT_VERSION`, in place.

    Only file attributes change (version 1 -> 2: ``legs`` and ``grid`` become ``morphology``, ``config``
    becomes ``collection`` with the ``reference`` controller, ``controller`` and ``source`` are added); the
    episodes are untouched, so models evaluated on the old files score the same on the upgraded ones.

    Returns:
        Whether the shard was upgraded (False if it already was of this version).

    Raises:
        ShardError: If the file is not a readable shard, or of a version this pi-gym cannot upgrade.
    """
    try:
        f = h5py.File(path, "r+")
    except OSError as err:
        raise ShardError(path, f"not a readable HDF5 file (truncated or corrupt?): {err}") from None
    with f:
        version = int(f.attrs.get("format_version", -1))
        if f.attrs.get("format") != FORMAT or version == FORMAT_VERSION:
            ShardMeta.from_attrs(path, f.attrs)  # refuses what is not a shard
            return False
        if version not in UPGRADABLE:
            raise ShardVersionError(path, version)
        collection = json.loads(f.attrs["config"]) if "config" in f.attrs else None
        if collection is not None:
            collection |= {"controller": "reference", "controller_settings": {}}
        placement = {"legs": json.loads(f.attrs["legs"]), "grid": json.loads(f.attrs["grid"])}
        for name in ("config", "legs", "grid"):
            if name in f.attrs:
                del f.attrs[name]
        f.attrs.update(
            {
                "format_version": FORMAT_VERSION,
                "morphology": json.dumps(Morphology.from_dict(placement).to_dict()),
                "collection": json.dumps(collection),
                "controller": json.dumps({"name": "reference" if collection else "unknown", "settings": {}}),
                "source": "pi-gym collect" if collection else f"imported (format version {version})",
            }
        )
    return True


def upgrade(root: str | Path) -> list[Path]:
    """Upgrade every shard of a dataset directory to :data:`FORMAT_VERSION` (see :func:`upgrade_shard`).

    Returns:
        The shards that were upgraded.

    Example:
        >>> upgrade("data/b2")  # doctest: +SKIP
        [PosixPath('data/b2/shard-00000.h5'), ...]
    """
    return [path for path in shard_paths(root) if upgrade_shard(path)]


def decimate(src: str | Path, dst: str | Path, every: int) -> list[Path]:
    """Write a copy of dataset ``src`` into ``dst`` that keeps every ``every``-th sample of each episode.

    The copy is what sampling the same episodes ``every`` times more slowly records: samples
    ``every - 1, 2 every - 1, ...`` (the last of each group, so a copy's sample ``k`` is at time
    ``(k + 1) every dt``, like a dataset collected at that rate), with ``dt`` scaled by ``every``. The
    collection settings stay those the episodes were collected with; ``source`` says the copy is decimated.
    Models of two sample rates then compare on the same walking.

    Args:
        src: A dataset directory.
        dst: A new, empty or absent directory.
        every: Keep one sample in ``every`` (>= 2).

    Returns:
        The shards written.

    Raises:
        ValueError: If ``every`` is not an integer >= 2, ``src`` holds no shard or ``dst`` already does.

    Example:
        >>> decimate("data/b2-100hz", "data/b2-50hz", 2)  # doctest: +SKIP
        [PosixPath('data/b2-50hz/shard-00000.h5'), ...]
    """
    if isinstance(every, bool) or not isinstance(every, int) or every < 2:
        raise ValueError(f"every is the integer number of samples kept one of (>= 2), got {every!r}")
    dst = Path(dst)
    if any(dst.glob(SHARD_GLOB)):
        raise ValueError(f"{dst} already holds shards; decimate writes into a new directory")
    paths = shard_paths(src)
    dst.mkdir(parents=True, exist_ok=True)
    written = []
    for path in paths:
        meta, episodes = read_index(path)
        copies = []
        for episode in episodes:
            arrays = {k: v[every - 1 :: every] for k, v in read_episode(episode).items()}
            steps = len(arrays["signals"])
            attrs = {**episode.attrs, "dt": episode.attrs["dt"] * every, "steps": steps}
            copies.append({**arrays, "attrs": attrs})
        source = f"{meta.source}, decimated: one sample in {every}"
        written.append(write_shard(dst / path.name, copies, replace(meta, dt=meta.dt * every, source=source)))
    return written
