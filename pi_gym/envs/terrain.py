"""Terrains as heightfields: flat ground, uneven ground of random boxes, and pyramid stairs.

A terrain is a ``(n, n)`` grid of heights in metres over a square of side :data:`SIZE` centred on the origin,
where the robot starts. Heights are written into the model's heightfield at reset, so changing the terrain
needs no recompilation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

TERRAINS = ("flat", "uneven", "stairs")
"""Terrain names."""

SIZE = 16.0
"""Side of the terrain square, metres."""

CELLS = 320
"""Heightfield resolution: cells per side (5 cm)."""

MAX_HEIGHT = 0.6
"""Highest point a terrain may have, metres (the heightfield's vertical scale)."""

EDGE = SIZE / 2 - 1.0
"""Half-width of the square in which a terrain that ends in a cliff can be walked: 1 m inside its edge."""

CLIFF = 0.1
"""A terrain whose border stands more than this above the floor beyond it ends in a cliff, metres."""


def check_terrain(name: str) -> str:
    """Validate a terrain name, listing the valid ones."""
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; choose from {list(TERRAINS)}")
    return name


def generate(name: str, rng: np.random.Generator) -> NDArray[np.float64]:
    """Heights ``(CELLS, CELLS)`` of a freshly randomised terrain; rows run along y, columns along x.

    - ``flat``: all zero.
    - ``uneven``: square boxes of side 0.4 m with heights uniform in [0, h], h uniform in [3, 6] cm; the 1.2 m
      square around the start is flat.
    - ``stairs``: a pyramid pit: concentric square steps 0.3 m deep that rise outward by a step height
      uniform in [3, 7] cm, from a flat 1 m landing at the start, up to the heightfield's ceiling.
    """
    check_terrain(name)
    axis = (np.arange(CELLS) + 0.5) * SIZE / CELLS - SIZE / 2
    x, y = np.meshgrid(axis, axis)
    if name == "flat":
        return np.zeros((CELLS, CELLS))
    if name == "uneven":
        block = 0.4
        n = int(np.ceil(SIZE / block))
        heights = rng.uniform(0.0, rng.uniform(0.03, 0.06), (n, n))
        ix = np.clip(((x + SIZE / 2) / block).astype(int), 0, n - 1)
        iy = np.clip(((y + SIZE / 2) / block).astype(int), 0, n - 1)
        out = heights[iy, ix]
        out[(np.abs(x) < 0.6) & (np.abs(y) < 0.6)] = 0.0
        return out
    step_height, depth, landing = rng.uniform(0.03, 0.07), 0.3, 0.5
    ring = np.floor(
        np.maximum(np.maximum(np.abs(x), np.abs(y)) - landing, 0.0) / depth
        + (np.maximum(np.abs(x), np.abs(y)) > landing)
    )
    return np.minimum(ring * step_height, MAX_HEIGHT)


def ends_in_cliff(heights: NDArray[np.float64]) -> bool:
    """Whether the border of ``heights`` stands more than :data:`CLIFF` above the floor beyond the terrain.

    Example:
        >>> rng = np.random.default_rng(0)
        >>> ends_in_cliff(generate("stairs", rng)), ends_in_cliff(generate("uneven", rng))
        (True, False)
    """
    border = np.concatenate([heights[0], heights[-1], heights[:, 0], heights[:, -1]])
    return bool(border.max() > CLIFF)


def height_at(heights: NDArray[np.float64], x: float, y: float) -> float:
    """Terrain height under a point (nearest cell)."""
    col = int(np.clip((x + SIZE / 2) / SIZE * CELLS, 0, CELLS - 1))
    row = int(np.clip((y + SIZE / 2) / SIZE * CELLS, 0, CELLS - 1))
    return float(heights[row, col])
