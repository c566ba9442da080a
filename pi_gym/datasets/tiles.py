"""PI tiles: leg grids cut into one image per leg, the input of the contact models and the PI policies."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..signals import SIGNALS, Layout


def tile_names(layout: Layout) -> list[str]:
    """Names of the PI tiles of ``layout``, in model input order: ``joint_pos/LF``, ..., ``base_ang_vel``.

    Example:
        >>> from pi_gym.morphology import Leg, Morphology
        >>> legs = Morphology("base", (Leg("L", (0, 0)), Leg("R", (0, 1))), (1, 2))
        >>> tile_names(Layout(("joint_pos", "base_ang_vel"), legs))
        ['joint_pos/L', 'joint_pos/R', 'base_ang_vel']
    """
    return [
        f"{s}/{leg.name}" if SIGNALS[s].per_leg else s
        for s in layout.signals
        for leg in (layout.morphology.legs if SIGNALS[s].per_leg else [None])
    ]


def pi_tiles(
    images: Mapping[str, NDArray[np.uint8]], layout: Layout, stack: Callable[..., Any] = np.stack
) -> NDArray[np.uint8]:
    """Split leg grids into per-leg images: ``{signal: (..., 3, H, W)}`` -> ``(..., N, 3, 2w, 2w)``.

    The tiles follow :func:`tile_names`: for each leg signal one tile per leg (cut from the leg's grid
    cell), then one per trunk signal. ``stack`` joins them (called with ``axis=-4``); ``torch.stack`` tiles
    torch tensors, as the contact head's ONNX graph does.

    Example:
        >>> import gymnasium as gym, pi_gym
        >>> env = pi_gym.PIObservation(gym.make("Ant-v5"))
        >>> pi_tiles(env.reset(seed=0)[0], env.layout).shape
        (18, 3, 20, 20)
    """
    tiles = []
    for s in layout.signals:
        image = images[s]
        if not SIGNALS[s].per_leg:
            tiles.append(image)
            continue
        size = image.shape[-1] // layout.morphology.grid[1]
        for leg in layout.morphology.legs:
            r, c = leg.cell
            tiles.append(image[..., r * size : (r + 1) * size, c * size : (c + 1) * size])
    return stack(tiles, axis=-4)
