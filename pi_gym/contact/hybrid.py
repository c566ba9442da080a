"""A contact model of PIs and the raw window side by side, to ask whether the images add to the window.

On one robot's data the raw-window MLP beats every PI model (docs/results.md). A :class:`Hybrid` reads
both inputs of the same windows (a :class:`Pair`); ``benchmarks/pi_window.py`` trains it beside the MLP and
the PI LightCNN on the same windows.
"""

from __future__ import annotations

import torch
from torch import nn

from .models import LightCNN, WindowMLP, classifier, fused_maps

MODELS = ("mlp", "light_cnn", "hybrid")
"""The models :func:`build` makes: the raw-window MLP, the PI LightCNN and the two together."""


class Pair:
    """PI tiles and raw windows of the same windows, indexed together (what ``fit`` slices).

    Example:
        >>> x = Pair(torch.zeros(4, 18, 3, 20, 20, dtype=torch.uint8), torch.zeros(4, 10, 54))
        >>> len(x[1:3]), x[1:3].windows.shape
        (2, torch.Size([2, 10, 54]))
    """

    def __init__(self, tiles: torch.Tensor, windows: torch.Tensor) -> None:
        self.tiles, self.windows = tiles, windows

    def __len__(self) -> int:
        return len(self.tiles)

    def __getitem__(self, index: torch.Tensor | slice) -> Pair:
        return Pair(self.tiles[index], self.windows[index])


class Hybrid(nn.Module):
    """A LightCNN's fused maps and a WindowMLP's last hidden layer, concatenated, into one classifier.

    The models' own layers, trained together from scratch: a model that reads both the PIs and the raw
    window, to tell whether the images carry anything the raw window lacks (``benchmarks/pi_window.py``).
    """

    def __init__(self, light: LightCNN, mlp: WindowMLP, hidden: int = 128, dropout: float = 0.3) -> None:
        super().__init__()
        self.light, self.mlp = light, mlp
        features = light.head[1].in_features + mlp.net[-1].in_features  # what each one's own classifier reads
        self.head = classifier(features, hidden, dropout, light.config["n_classes"])

    def forward(self, x: Pair) -> torch.Tensor:
        """Logits ``(B, n_classes)`` of the tiles and windows of ``B`` windows."""
        maps = fused_maps(x.tiles, self.light.encoder, self.light.fusion).flatten(1)
        hidden = self.mlp.net[:-1]((x.windows - self.mlp.mean) / self.mlp.std)
        return self.head(torch.cat([maps, hidden], 1))


def build(name: str, x: Pair) -> tuple[nn.Module, str]:
    """A fresh model of ``name`` (one of :data:`MODELS`) for inputs like ``x``, and which input it reads.

    Example:
        >>> x = Pair(torch.randint(0, 256, (8, 18, 3, 20, 20), dtype=torch.uint8), torch.randn(8, 10, 54))
        >>> model, reads = build("hybrid", x)
        >>> reads, model(x).shape
        ('both', torch.Size([8, 16]))
    """
    if name == "mlp":
        return WindowMLP.for_inputs(x.windows, 10), "windows"
    if name == "light_cnn":
        return LightCNN.for_inputs(x.tiles, 10), "tiles"
    return Hybrid(LightCNN.for_inputs(x.tiles, 10), WindowMLP.for_inputs(x.windows, 10)), "both"
