"""Pictures of PI observations for people: upscaled without smoothing, labelled with signals, legs, time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .extras import require
from .signals import SIGNALS, Layout


def _figure(observations: Sequence[dict[str, NDArray]], layout: Layout, times: Sequence[str]):
    require("matplotlib", "viz", "drawing PIs").use("Agg")
    plt = require("matplotlib.pyplot", "viz", "drawing PIs")

    signals = [s for s in layout.signals if s in observations[0]]
    widths = [observations[0][s].shape[2] for s in signals]
    fig, axes = plt.subplots(
        len(observations), len(signals), figsize=(sum(widths) / 14 + 0.5, 2.2 * len(observations) + 0.4),
        gridspec_kw={"width_ratios": widths}, squeeze=False,
    )  # fmt: skip
    legs = layout.morphology.cell_legs()
    for row, (obs, label) in enumerate(zip(observations, times, strict=True)):
        for col, signal in enumerate(signals):
            ax = axes[row, col]
            ax.imshow(np.transpose(obs[signal], (1, 2, 0)), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{signal}\n{label}" if col == 0 else signal, fontsize=8)
            if SIGNALS[signal].per_leg:
                tile = obs[signal].shape[1] // layout.morphology.grid[0]
                for i, leg in enumerate(legs):
                    r, c = divmod(i, layout.morphology.grid[1])
                    text = leg.name if leg else "-"
                    ax.text(
                        c * tile + 0.5, r * tile + 2.5, text, color="white", fontsize=6, fontweight="bold"
                    )
    fig.tight_layout()
    return fig


def save_rollout(
    observations: Sequence[dict[str, NDArray]], layout: Layout, path: str | Path, dt: float | None = None,
    rows: int = 4, fps: int = 10,
) -> Path:  # fmt: skip
    """Write PI observations of a rollout as a PNG (``rows`` moments, one per row) or an animated GIF.

    Args:
        observations: One PI observation (``{signal: (3, H, W) uint8}``) per step.
        layout: The observation's layout (signals and legs, for the labels).
        path: ``*.png`` or ``*.gif``.
        dt: Seconds per step for the time labels (step numbers if None).
        rows: Moments shown in a PNG, evenly spaced over the rollout.
        fps: Frames per second of a GIF.

    Returns:
        The path written.
    """
    path = Path(path)
    if path.suffix.lower() not in (".png", ".gif"):
        raise ValueError(f"expected an output path ending in .png or .gif, got {str(path)!r}")
    if not observations:
        raise ValueError("no observations to render")

    def label(step: int) -> str:
        return f"t = {step * dt:.2f} s" if dt else f"step {step}"

    plt = require("matplotlib.pyplot", "viz", "drawing PIs")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".png":
        steps = np.unique(np.linspace(0, len(observations) - 1, min(rows, len(observations))).astype(int))
        fig = _figure([observations[s] for s in steps], layout, [label(s) for s in steps])
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path
    image = require("PIL.Image", "viz", "writing a GIF")
    frames = []
    for step, obs in enumerate(observations):
        fig = _figure([obs], layout, [label(step)])
        fig.canvas.draw()
        frames.append(image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]))
        plt.close(fig)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path
