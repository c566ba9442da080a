"""Contact statistics of a rollout dataset per (gait, friction): duty factor, slips, contact changes, falls.

A foot slips when it is in contact and its sole moves faster than :data:`SLIP_SPEED` horizontally in the
world: the ``foot_speed`` a collection records at every step. Imported data without it (Lin et al.'s ``.mat``
files) has duty factors and contact changes, from its labels, but no slip statistics.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .reader import RolloutDataset

SLIP_SPEED = 0.1
"""Horizontal sole speed (m/s) above which a foot in contact slips (the MPC's friction estimate's too)."""


def contact_events(
    contact: NDArray[np.bool_], speed: NDArray[np.float64], slip_speed: float = SLIP_SPEED
) -> dict[str, NDArray[np.int64]]:
    """Per leg, counts of one episode's contacts ``(T, legs)`` and horizontal foot speeds ``(T, legs)``.

    ``stance``: samples in contact; ``slip``: those whose foot moves faster than ``slip_speed`` m/s;
    ``slip_events``: runs of consecutive slipping stance samples; ``contact_changes``: touchdowns and
    liftoffs (the contact differs from the sample before). A NaN speed (not recorded) never slips.

    Example:
        >>> contact = np.array([[1], [1], [1], [0], [1], [1]], dtype=bool)
        >>> speed = np.array([[0.2], [0.3], [0.0], [0.5], [0.2], [0.0]])
        >>> {k: v.tolist() for k, v in contact_events(contact, speed).items()}
        {'stance': [5], 'slip': [3], 'slip_events': [2], 'contact_changes': [2]}
    """
    slip = contact & (speed > slip_speed)
    before = np.vstack([np.zeros_like(slip[:1]), slip[:-1]])
    return {
        "stance": contact.sum(0),
        "slip": slip.sum(0),
        "slip_events": (slip & ~before).sum(0),
        "contact_changes": (contact[1:] != contact[:-1]).sum(0),
    }


def statistics(dataset: RolloutDataset, slip_speed: float = SLIP_SPEED) -> list[dict[str, Any]]:
    """Contact statistics per (behaviour, gait, friction): duty factor per leg, slip and contact changes.

    Episodes of other behaviours (``walk``, ``stand``, ... of :mod:`~pi_gym.datasets.behaviours`; ``walk``
    where unrecorded) are never pooled: a standing robot's duty factor is 1.

    ``slip_fraction`` is the share of stance samples that slip, ``slip_events_per_foot_s`` the runs of
    slipping stance samples and ``contact_changes_per_foot_s`` the touchdowns and liftoffs per foot and
    second (:func:`contact_events`). The slip statistics are NaN where an episode recorded no foot speed,
    the rates where one recorded no sample period.

    Example:
        >>> rows = statistics(RolloutDataset("data/b2"))  # doctest: +SKIP
        >>> rows[0]["gait"], rows[0]["duty_factor"]  # doctest: +SKIP
        ('crawl', [0.56, 0.57, 0.66, 0.63])
    """
    rows: dict[tuple, dict[str, Any]] = {}
    for i, episode in enumerate(dataset.episodes):
        arrays = dataset.read(i, ("contact", "foot_speed"))
        contact, speed = arrays["contact"].astype(bool), arrays["foot_speed"]
        key = (
            episode.attrs.get("behaviour", "walk"),
            episode.attrs["gait"],
            float(episode.attrs["friction"]),
        )
        row = rows.setdefault(
            key, {"steps": 0, "seconds": 0.0, "speeds": True, "episodes": 0, "falls": 0, "terrains": set()}
        )
        for name, count in contact_events(contact, speed, slip_speed).items():
            row[name] = row.get(name, 0) + count
        row["steps"] += len(contact)
        row["seconds"] += len(contact) * float(episode.attrs["dt"])
        row["speeds"] &= bool(np.isfinite(speed).all())
        row["episodes"] += 1
        row["falls"] += int(bool(episode.attrs["fell"]))
        row["terrains"].add(str(episode.attrs["terrain"]))
    out = []
    for (behaviour, gait, friction), row in sorted(rows.items()):
        duty, seconds, nan = row["stance"] / max(row["steps"], 1), row["seconds"], float("nan")
        slip = row["slip"].sum() / max(row["stance"].sum(), 1), _per_foot_second(row["slip_events"], seconds)
        slip_fraction, slip_events = map(float, slip) if row["speeds"] else (nan, nan)
        out.append(
            {
                "behaviour": behaviour,
                "gait": gait,
                "friction": friction,
                "episodes": row["episodes"],
                "falls": row["falls"],
                "steps": row["steps"],
                "terrains": sorted(row["terrains"]),
                "duty_factor": duty.round(3).tolist(),
                "duty_factor_mean": float(duty.mean()),
                "slip_fraction": slip_fraction,
                "slip_events_per_foot_s": slip_events,
                "contact_changes_per_foot_s": _per_foot_second(row["contact_changes"], seconds),
            }
        )
    return out


def _per_foot_second(count: NDArray[np.int64], seconds: float) -> float:
    """Counts per leg ``count`` over ``seconds``, per foot and second (NaN without a duration)."""
    return float(count.sum() / len(count) / seconds) if seconds > 0 else float("nan")
