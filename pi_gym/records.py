"""Benchmark records: a shared queue's claims, committing finished records, and a result's spread.

The benchmarks that train many runs (:mod:`pi_gym.policies.benchmark`, :mod:`pi_gym.contact.protocol`)
keep one small record per finished run in the checkout and skip the runs that have one, so a queue stopped
anywhere resumes. Several processes share a queue by claiming a run while they train it (:func:`claimed`);
each finished record is committed alone (:func:`git_commit`). A script whose runs share one JSON file keeps
them with the settings that made them (:func:`open_runs`, :func:`add_run`). Tables give each result's mean
over seeds with its bootstrap interval (:func:`mean_ci`), and two results' difference paired by seed
(:func:`paired`). What made a record is
:func:`pi_gym.provenance.provenance`.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .provenance import differences


def mean_ci(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean of ``values`` and its percentile bootstrap confidence interval (10,000 resamples, seeded).

    With one value the interval is that value. Over a handful of seeds the bootstrap interval is narrower
    than a t interval would be: it says how the seeds spread, not where the mean of many more would lie.

    Example:
        >>> mean, low, high = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
        >>> mean, low < mean < high
        (3.0, True)
    """
    values = np.asarray(values, dtype=float)
    mean = float(values.mean())
    if len(values) < 2 or np.all(values == values[0]):
        return mean, mean, mean
    result = stats.bootstrap(
        (values,), np.mean, confidence_level=confidence, n_resamples=10_000, method="percentile",
        random_state=np.random.default_rng(0),
    )  # fmt: skip
    return mean, float(result.confidence_interval.low), float(result.confidence_interval.high)


def paired(
    values: Mapping[int, float], baseline: Mapping[int, float]
) -> tuple[float, float, float, list[float]] | None:
    """``values - baseline`` seed by seed over the seeds both have (in seed order): :func:`mean_ci` and each.

    None if they share no seed.

    Example:
        >>> paired({0: 3.0, 1: 5.0, 2: 4.0}, {0: 1.0, 1: 2.0})
        (2.5, 2.0, 3.0, [2.0, 3.0])
        >>> paired({0: 1.0}, {1: 1.0}) is None
        True
    """
    diffs = [values[s] - baseline[s] for s in sorted(values) if s in baseline]
    return (*mean_ci(diffs), diffs) if diffs else None


def interval_text(
    mean: float, low: float, high: float, seeds: int, digits: int = 2, sign: bool = False
) -> str:
    """A mean over seeds and its interval as a table's cell reads it: ``mean [low, high]``.

    Over one seed, the value alone (one seed has no interval). ``sign`` writes a difference's ``+``.

    Example:
        >>> interval_text(*mean_ci([93.5, 94.1]), seeds=2), interval_text(0.5, 0.5, 0.5, seeds=1, sign=True)
        ('93.80 [93.50, 94.10]', '+0.50')
    """
    form = f"{{:{'+' if sign else ''}.{digits}f}}"
    text = form.format(mean)
    return text if seeds == 1 else f"{text} [{form.format(low)}, {form.format(high)}]"


def paired_points(diff: tuple[float, float, float, list[float]]) -> str:
    """A :func:`paired` difference of percentages as a table's line reads it.

    Example:
        >>> paired_points((0.5, 0.25, 0.75, [0.25, 0.75]))
        '+0.50 [+0.25, +0.75] points, per seed +0.25, +0.75'
    """
    *value, each = diff
    per_seed = ", ".join(f"{d:+.2f}" for d in each)
    return f"{interval_text(*value, seeds=len(each), sign=True)} points, per seed {per_seed}"


@contextmanager
def claimed(folder: Path) -> Iterator[bool]:
    """Hold the run in ``folder`` for this process while the block runs; False if another process holds it.

    The hold is an exclusive ``flock`` on ``folder / "claim"`` (the holder's pid written in it, for people):
    the system releases it when the block ends or the process dies, so no claim outlives its process and no
    two processes hold one run. The block should check again that the run is still to do: another process
    may have finished it just before.

    Example:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> with claimed(folder) as mine:
        ...     with claimed(folder) as again:  # another hold, as another process's would be
        ...         mine, again
        (True, False)
    """
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / "claim", os.O_CREAT | os.O_WRONLY, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        except OSError as err:
            raise OSError(f"cannot hold {folder / 'claim'} (a file system without flock?): {err}") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        yield True
    finally:
        os.close(fd)  # releases the lock


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all: a reader never sees half of it (its folder made).

    Example:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "run" / "run.json"
        >>> write_atomically(path, "{}"); path.read_text()
        '{}'
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text)
    partial.replace(path)


@contextmanager
def folder_written_whole(folder: Path) -> Iterator[Path]:
    """An empty folder beside ``folder`` to write into, renamed ``folder`` when the block ends without error.

    A stop while writing leaves no half-written ``folder``, only ``<folder>.partial-<pid>``, which a later try
    by a process of that pid empties.

    Raises:
        ValueError: If ``folder`` exists already.

    Example:
        >>> import tempfile
        >>> data = Path(tempfile.mkdtemp()) / "data"
        >>> with folder_written_whole(data) as partial:
        ...     _ = (partial / "shard-00000.h5").write_bytes(b"")
        >>> [p.name for p in data.iterdir()]
        ['shard-00000.h5']
    """
    if folder.exists():
        raise ValueError(f"{folder} exists already; it is written whole or not at all, into a new path")
    partial = folder.with_name(f"{folder.name}.partial-{os.getpid()}")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    yield partial
    partial.rename(folder)


def git_commit(path: Path, message: str) -> None:
    """Commit ``path`` (a file or folder) alone in the repository that holds it, retrying a held index lock.

    Other staged changes stay staged and out of the commit (``git commit -- path``).
    """
    folder, spec = (path, ".") if path.is_dir() else (path.parent, path.name)
    for _ in range(5):
        add = subprocess.run(["git", "-C", str(folder), "add", spec], capture_output=True, text=True)
        commit = subprocess.run(
            ["git", "-C", str(folder), "commit", "-q", "-m", message, "--", spec],
            capture_output=True,
            text=True,
        )
        if add.returncode == 0 and commit.returncode == 0:
            return
        if "index.lock" not in add.stderr + commit.stderr:
            raise RuntimeError(f"could not commit {path}: {(add.stderr + commit.stderr).strip()}")
        time.sleep(2)
    raise RuntimeError(f"could not commit {path}: the index stayed locked")


def open_runs(path: Path, settings: dict[str, Any]) -> dict[str, Any]:
    """The runs a script wrote to ``path`` so far, ``{"settings": settings, "runs": [...]}``; none if no file.

    Raises:
        ValueError: If ``path`` holds runs made with other settings (each that differs is named).

    Example:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "runs.json"
        >>> add_run(path, open_runs(path, {"epochs": 10}), {"seed": 0})
        >>> open_runs(path, {"epochs": 10})["runs"]
        [{'seed': 0}]
        >>> open_runs(path, {"epochs": 5})
        Traceback (most recent call last):
        ...
        ValueError: ... was made with other settings (epochs: 10 there, 5 here); move it away to run again
    """
    if not path.is_file():
        return {"settings": settings, "runs": []}
    record = json.loads(path.read_text())
    if record["settings"] != settings:
        changed = differences(record["settings"], settings)
        raise ValueError(f"{path} was made with other settings ({changed}); move it away to run again")
    return record


def add_run(path: Path, record: dict[str, Any], run: dict[str, Any]) -> None:
    """Append a finished ``run`` to ``record`` (from :func:`open_runs`) and write it to ``path`` at once."""
    record["runs"].append(run)
    write_atomically(path, json.dumps(record, indent=1))  # a stop while writing loses no earlier run
