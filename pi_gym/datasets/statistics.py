"""Contact statistics of a rollout dataset: duty factor per leg, slipping and falls per (gait, friction)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .reader import RolloutDataset


def statistics(dataset: RolloutDataset, slip_speed: float = 0.1) -> list[dict[str, Any]]:
    """Contact statistics per (gait, friction): duty factor per leg and how often a foot in contact slips.

    A foot slips when it is in contact and moves faster than ``slip_speed`` m/s horizontally.

    Example:
        >>> rows = statistics(RolloutDataset("data/b2"))  # doctest: +SKIP
        >>> rows[0]["gait"], rows[0]["duty_factor"]  # doctest: +SKIP
        ('crawl', [0.56, 0.57, 0.66, 0.63])
    """
    rows: dict[tuple, dict[str, Any]] = {}
    for i, episode in enumerate(dataset.episodes):
        arrays = dataset.read(i, ("contact", "foot_speed"))
        contact, speed = arrays["contact"].astype(bool), arrays["foot_speed"]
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
