"""Rollout datasets, without torch: the HDF5 shard format, collection, reader, statistics, Lin et al. files.

Modules: :mod:`~pi_gym.datasets.format` (the shard schema: write, check, open, metadata, format version,
decimation), :mod:`~pi_gym.datasets.collect` (controllers walk envs x gaits into shards, in worker processes
or on Ray), :mod:`~pi_gym.datasets.reader` (:class:`RolloutDataset`: episodes, filters, splits, windows),
:mod:`~pi_gym.datasets.statistics`, :mod:`~pi_gym.datasets.lin_mat` (the Mini Cheetah ``.mat`` files),
:mod:`~pi_gym.datasets.contact_states` (the 16-class contact code) and :mod:`~pi_gym.datasets.tiles` (PI
images cut into per-leg tiles).

Example:
    >>> from pi_gym.datasets import CollectConfig, RolloutDataset, collect
    >>> collect(CollectConfig("go1", samples=2000, out="data/go1"))  # doctest: +SKIP
    >>> x, contact = RolloutDataset("data/go1", window=10).raw_windows()  # doctest: +SKIP
"""

from __future__ import annotations

from ..signals import DEFAULT_NOISE
from .collect import CollectConfig, collect, rollout
from .contact_states import contact_state, state_contacts
from .format import (
    FORMAT_VERSION,
    EpisodeInfo,
    ShardError,
    ShardMeta,
    check_shard,
    decimate,
    read_index,
    upgrade,
    write_shard,
)
from .lin_mat import export_mat, import_mat, lin_state
from .reader import RolloutDataset, stream_windows
from .statistics import statistics
from .tiles import pi_tiles, tile_names

__all__ = [
    "DEFAULT_NOISE",
    "FORMAT_VERSION",
    "CollectConfig",
    "EpisodeInfo",
    "RolloutDataset",
    "ShardError",
    "ShardMeta",
    "check_shard",
    "collect",
    "contact_state",
    "decimate",
    "export_mat",
    "import_mat",
    "lin_state",
    "pi_tiles",
    "read_index",
    "rollout",
    "state_contacts",
    "statistics",
    "stream_windows",
    "tile_names",
    "upgrade",
    "write_shard",
]
