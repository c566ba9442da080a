"""The ``.mat`` files of the real Mini Cheetah contact dataset (Lin et al. 2021), to and from shards.

Its ``.mat`` files hold, per time step, ``q`` and ``qd`` (12 joint angles and velocities), ``imu_acc`` and
``imu_omega`` (3 each), ``p`` and ``v`` (12 foot positions and velocities) and ``contacts`` (4 booleans),
with the legs ordered RF, LF, RH, LH (three joints or x, y, z per leg) and the contact class
``8 RF + 4 LF + 2 RH + LH``. pi-gym orders legs LF, RF, LH, RH (class ``8 LF + 4 RF + 2 LH + RH``). Files
are read with ``scipy.io.loadmat``, which unpickles nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.io
from numpy.typing import NDArray

from ..encoding import ENCODING_VERSION
from ..morphology import Leg, Morphology
from ..signals import DEFAULT_SIGNALS, SIGNALS, Layout
from .contact_states import contact_state
from .format import SHARD_GLOB, ShardMeta, shard_name, write_shard
from .reader import RolloutDataset

LIN_LEGS = ("RF", "LF", "RH", "LH")
"""Leg order of the .mat files."""

TO_PI_GYM = np.array([1, 0, 3, 2])
"""Column ``i`` of pi-gym's leg order (LF, RF, LH, RH) is column ``TO_PI_GYM[i]`` of the .mat order, and back
(the swap is its own inverse)."""

FIELDS = {
    "joint_pos": "q",
    "joint_vel": "qd",
    "foot_pos": "p",
    "foot_vel": "v",
    "base_ang_vel": "imu_omega",
    "base_lin_acc": "imu_acc",
}
"""pi-gym signal -> .mat field."""

LEGS = tuple(
    Leg(name, cell) for name, cell in (("LF", (0, 0)), ("RF", (0, 1)), ("LH", (1, 0)), ("RH", (1, 1)))
)

SOURCE = "Lin et al. 2021 Mini Cheetah contact dataset (.mat)"


def lin_state(contact: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The .mat class ``8 RF + 4 LF + 2 RH + LH`` of pi-gym-ordered contacts ``(..., 4)`` (LF, RF, LH, RH).

    Example:
        >>> int(lin_state(np.array([True, False, False, False])))  # only the left front foot
        4
    """
    return contact_state(np.asarray(contact)[..., TO_PI_GYM])


def _legs(array: NDArray, width: int) -> NDArray:
    """Reorder ``(T, 4 * width)`` from .mat leg order to pi-gym's and back."""
    return array.reshape(len(array), 4, width)[:, TO_PI_GYM].reshape(len(array), 4 * width)


def import_mat(paths: Sequence[str | Path], out: str | Path, dt: float | None = None) -> Path:
    """Convert .mat files (one episode each) into one shard ``out/shard-00000.h5`` readable by RolloutDataset.

    The signals are stored as both noisy and clean (a real robot has no clean copy); contact forces, feet
    speeds and commands, which the files lack, are NaN.

    Raises:
        ValueError: If a file lacks a field or a field has another shape (the message names the file), or
            ``out`` holds shards already.

    Example:
        >>> import_mat(["air_walking_gait.mat"], "data/mini_cheetah")  # doctest: +SKIP
        PosixPath('data/mini_cheetah/shard-00000.h5')
    """
    if any(Path(out).glob(SHARD_GLOB)):
        raise ValueError(f"{out} holds shards already: import into an empty directory")
    layout = Layout(DEFAULT_SIGNALS, Morphology("base", LEGS, (2, 2)))
    episodes = []
    for path in paths:
        mat = scipy.io.loadmat(path)
        missing = [f for f in (*FIELDS.values(), "contacts") if f not in mat]
        if missing:
            raise ValueError(
                f"{path}: missing fields {missing}; expected q, qd, imu_acc, imu_omega, p, v, contacts"
            )
        steps = len(mat["contacts"])
        columns = []
        for signal in layout.signals:
            value = np.asarray(mat[FIELDS[signal]], dtype=np.float64)
            width = 3 * (len(LEGS) if SIGNALS[signal].per_leg else 1)  # a triplet per leg, or the trunk's
            if value.shape != (steps, width):
                raise ValueError(
                    f"{path}: field {FIELDS[signal]!r} has shape {value.shape}, expected ({steps}, {width})"
                )
            columns.append(_legs(value, 3) if SIGNALS[signal].per_leg else value)
        signals = np.concatenate(columns, axis=1).astype(np.float32)
        episodes.append(
            {
                "signals": signals,
                "clean_signals": signals,
                "contact": _legs(np.asarray(mat["contacts"]).astype(bool), 1),
                "contact_force": np.full((steps, 4, 3), np.nan, np.float32),
                "foot_speed": np.full((steps, 4), np.nan, np.float32),
                "command": np.full((steps, 3), np.nan, np.float32),
                "attrs": {
                    "robot": "mini_cheetah",
                    "terrain": Path(path).stem,
                    "gait": "unknown",
                    "friction": np.nan,
                    "seed": -1,
                    "dt": np.nan if dt is None else dt,
                    "encoding_version": ENCODING_VERSION,
                    "fell": False,
                    "steps": steps,
                    "source": f"{SOURCE}: {Path(path).name}",
                },
            }
        )
    meta = ShardMeta(
        robot="mini_cheetah",
        layout=layout,
        dt=np.nan if dt is None else dt,
        controller="unknown (real robot)",
        source=SOURCE,
    )
    Path(out).mkdir(parents=True, exist_ok=True)
    return write_shard(Path(out) / shard_name(0), episodes, meta)


def export_mat(dataset: RolloutDataset, episode: int, path: str | Path) -> Path:
    """Write one episode of a dataset as a .mat file in the Lin et al. layout.

    Example:
        >>> export_mat(RolloutDataset("data/go1"), 0, "go1-episode-0.mat")  # doctest: +SKIP
        PosixPath('go1-episode-0.mat')
    """
    missing = sorted(set(DEFAULT_SIGNALS) - set(dataset.file_signals))
    if missing:
        raise ValueError(f"the .mat layout needs signals {missing}, which the dataset lacks")
    x, contact = dataset.episode(episode, DEFAULT_SIGNALS)
    out, start = {}, 0
    for signal in DEFAULT_SIGNALS:
        width = int(np.prod(dataset.file_layout.shape(signal)))
        block = x[:, start : start + width]
        out[FIELDS[signal]] = _legs(block, 3) if width == 12 else block
        start += width
    out["contacts"] = _legs(contact.astype(np.uint8), 1)
    scipy.io.savemat(path, out)
    return Path(path)
