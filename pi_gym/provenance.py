"""What made a result: the code commit, whether the tree had changes, the versions of the packages.

:func:`differences` says how a saved result's settings differ from today's.
"""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

PACKAGES = ("pi-gym", "numpy", "torch", "gymnasium", "mujoco", "stable-baselines3", "sb3-contrib", "scipy")
"""The packages whose versions a record names (those installed)."""

RESULTS = "benchmarks/results"
"""Where the benchmarks write their records in the checkout: changes there do not make the tree dirty."""


def code_version(root: str | Path | None = None) -> dict[str, Any]:
    """The git commit of the checkout at ``root`` (pi-gym's own by default) and whether its code has changes.

    ``dirty`` is True where a tracked file other than the benchmark records (:data:`RESULTS`) differs from the
    commit. Outside a git checkout (an installed wheel) both are ``None``.

    Example:
        >>> sorted(code_version())
        ['commit', 'dirty']
    """
    root = Path(root) if root is not None else Path(__file__).resolve().parents[1]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30, check=True
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    changes = git("status", "--porcelain", "--untracked-files=no", "--", ".", f":(exclude){RESULTS}")
    return {"commit": commit, "dirty": bool(changes)}


def provenance() -> dict[str, Any]:
    """The code version (:func:`code_version`), Python's version and the versions of :data:`PACKAGES`.

    Example:
        >>> record = provenance()
        >>> sorted(record)
        ['commit', 'dirty', 'packages', 'python']
    """
    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return {**code_version(), "python": platform.python_version(), "packages": packages}


def differences(there: Mapping[str, Any], here: Mapping[str, Any]) -> str:
    """The settings in which a saved result (``there``) differs from today's (``here``), as one line.

    Each key that differs reads ``key: <saved value> there, <today's> here``, keys in sorted order, a key one
    side lacks as ``(none)``; the refusals to resume or mix results of other settings quote it.

    Example:
        >>> differences({"epochs": 10, "lr": 0.1, "gaits": ["trot"]}, {"epochs": 5, "lr": 0.1})
        "epochs: 10 there, 5 here; gaits: ['trot'] there, (none) here"
    """

    def shown(side: Mapping[str, Any], key: str) -> str:
        return repr(side[key]) if key in side else "(none)"

    keys = sorted(there.keys() | here.keys())
    return "; ".join(
        f"{k}: {shown(there, k)} there, {shown(here, k)} here"
        for k in keys
        if k not in there or k not in here or there[k] != here[k]
    )
