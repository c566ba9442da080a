"""Benchmark records: a shared queue's claims, committing finished records, and a result's spread.

The benchmarks that train many runs (:mod:`pi_gym.policies.benchmark`, :mod:`pi_gym.contact.protocol`)
keep one small record per finished run in the checkout and skip the runs that have one, so a queue stopped
anywhere resumes. Several processes share a queue by claiming a run before they train it (:func:`claim`);
each finished record is committed alone (:func:`git_commit`). A script whose runs share one JSON file keeps
them with the settings that made them (:func:`open_runs`, :func:`add_run`). Tables give each result's mean
over seeds with its bootstrap interval (:func:`mean_ci`), and two results' difference paired by seed
(:func:`paired`). What made a record is
:func:`pi_gym.provenance.provenance`.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats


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


def paired_points(diff: tuple[float, float, float, list[float]]) -> str:
    """A :func:`paired` difference of percentages as a table's line reads it.

    Example:
        >>> paired_points((0.5, 0.25, 0.75, [0.25, 0.75]))
        '+0.50 [+0.25, +0.75] points, per seed +0.25, +0.75'
    """
    mean, low, high, each = diff
    return f"{mean:+.2f} [{low:+.2f}, {high:+.2f}] points, per seed " + ", ".join(f"{d:+.2f}" for d in each)


def claim(folder: Path) -> bool:
    """Claim a run for this process (a ``claim`` file naming its pid); False if another live process holds it.

    A claim whose process is gone is stale and taken over. The caller removes ``folder / "claim"`` when the
    run is done or fails.

    Example:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> claim(folder), claim(folder)  # this process holds it already
        (True, True)
    """
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "claim"
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        try:
            pid = int(path.read_text() or 0)
            os.kill(pid, 0)
            return pid == os.getpid()
        except (ValueError, ProcessLookupError):  # a stale claim: its process is gone
            path.unlink(missing_ok=True)
            return claim(folder)
        except PermissionError:
            return False
    with os.fdopen(fd, "w") as f:
        f.write(str(os.getpid()))
    return True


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
        ValueError: ... was made with other settings: epochs 10 (now 5); move it away to run again
    """
    if not path.is_file():
        return {"settings": settings, "runs": []}
    record = json.loads(path.read_text())
    if record["settings"] != settings:
        keys = dict.fromkeys([*settings, *record["settings"]])
        changed = ", ".join(
            f"{k} {record['settings'].get(k)!r} (now {settings.get(k)!r})"
            for k in keys
            if record["settings"].get(k) != settings.get(k)
        )
        raise ValueError(f"{path} was made with other settings: {changed}; move it away to run again")
    return record


def add_run(path: Path, record: dict[str, Any], run: dict[str, Any]) -> None:
    """Append a finished ``run`` to ``record`` (from :func:`open_runs`) and write it to ``path`` at once."""
    record["runs"].append(run)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1))
