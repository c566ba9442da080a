"""Contacts at the physics rate against a sample rate: the foot hops that a sample period hides.

A dataset labels each sample with the contacts at its instant. Where a foot hops for less than a sample
period, a label is a sample of a faster signal: the hop is in the labels when an instant falls inside it,
at a time no sample of the signals marks. These functions measure that on contacts recorded at every
physics step (``benchmarks/contact_aliasing.py`` records them from the envs).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def airborne_spells(contact: NDArray[np.bool_]) -> list[tuple[int, int, int]]:
    """``(leg, start, stop)`` of every spell in the air of ``contact`` ``(T, legs)``, stop exclusive.

    Example:
        >>> airborne_spells(np.array([[1], [0], [0], [1], [0]], dtype=bool))
        [(0, 1, 3), (0, 4, 5)]
    """
    spells = []
    for leg in range(contact.shape[1]):
        change = np.diff(np.r_[1, contact[:, leg].astype(int), 1])
        starts, stops = np.flatnonzero(change == -1), np.flatnonzero(change == 1)
        spells += [(leg, int(a), int(b)) for a, b in zip(starts, stops, strict=True)]
    return spells


def aliasing(
    runs: list[NDArray[np.bool_]],
    heights: list[NDArray[np.float64]],
    every: int,
    dt: float,
    clearance: float = 0.002,
) -> dict[str, float]:
    """Statistics of contacts and foot heights at the physics rate, sampled every ``every`` physics steps.

    Args:
        runs: Per episode, the contacts ``(T, legs)`` at every physics step.
        heights: Per episode, the feet's heights above the ground ``(T, legs)`` (m).
        every: Physics steps per sample.
        dt: The physics step (s).
        clearance: Height (m) below which a foot in the air counts as down for
            ``airborne_share_above_clearance``.

    Returns the share of foot samples in the air, lift-offs per foot and second at the physics rate and as
    the samples see them, the share of airborne spells shorter than a sample period and of the airborne
    samples that lie in one, the median top (mm) of those spells, and the seconds read.
    ``airborne_share_above_clearance`` counts a foot in the air only if it is more than ``clearance`` (m)
    above the ground at the sample: the labels of a contact that tolerates hops below it.

    Example:
        >>> contact = np.array([[1], [0], [1], [1]], dtype=bool)  # a one-step hop, sampled every 2 steps
        >>> aliasing([contact], [np.where(contact, 0.0, 0.001)], 2, 0.5)["spells_shorter_than_a_sample"]
        1.0
    """
    seconds = sum(len(c) for c in runs) * dt
    fast = [airborne_spells(c) for c in runs]
    sampled = [c[every - 1 :: every] for c in runs]  # each sample: the contacts after its last physics step
    spells = sum(len(s) for s in fast)
    short, in_short, tops = 0, 0, []
    for c, h, episode in zip(runs, heights, fast, strict=True):
        instants = np.zeros(c.shape, dtype=bool)
        instants[every - 1 :: every] = True
        for leg, a, b in episode:
            if b - a < every:  # a spell shorter than a sample: the sampled instants in it, and its top
                short += 1
                in_short += int(instants[a:b, leg].sum())
                tops.append(h[a:b, leg].max())
    airborne = sum(int((~s).sum()) for s in sampled)
    above = sum(
        int((~s & (h[every - 1 :: every] > clearance)).sum()) for s, h in zip(sampled, heights, strict=True)
    )
    legs = runs[0].shape[1]
    return {
        "seconds": seconds,
        "airborne_share": airborne / sum(s.size for s in sampled),
        "airborne_share_above_clearance": above / sum(s.size for s in sampled),
        "lift_offs_per_foot_s": spells / legs / seconds,
        "sampled_lift_offs_per_foot_s": sum(len(airborne_spells(s)) for s in sampled) / legs / seconds,
        "spells_shorter_than_a_sample": short / max(1, spells),
        "airborne_samples_in_shorter_spells": in_short / max(1, airborne),
        "shorter_spells_median_top_mm": 1000 * float(np.median(tops)) if tops else float("nan"),
    }
