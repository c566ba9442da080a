"""Contact-state classifiers: the paper's ConcatCNN and a light CNN on PIs, and the baselines on raw windows.

Every model takes its raw input (uint8 PI tiles, or float windows of raw signals; its class says which in
``input_kind``) and does its own normalization, so a saved model is all that is needed to use it; every model
outputs logits over the ``2 ** n_legs`` contact states. ``kind`` names the model in its card,
``default_window`` is its window length unless one is given, and ``for_inputs`` builds a fresh model for
training inputs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from ..datasets import state_contacts
from .inputs import ModelInput


def fused_maps(x: torch.Tensor, encoder: nn.Module, fusion: nn.Module) -> torch.Tensor:
    """Tiles ``(B, N, 3, S, S)`` (uint8 0..255 or float 0..1) through a shared ``encoder``, then ``fusion``.

    Each tile goes through ``encoder``; the ``N`` maps are concatenated along the channels and fused.
    """
    if x.dtype == torch.uint8:
        x = x.float() / 255.0
    b, n = x.shape[:2]
    # channels-last: CPU max-pooling (and its backward) is several times faster in this layout
    maps = encoder(x.reshape(b * n, *x.shape[2:]).contiguous(memory_format=torch.channels_last))
    return fusion(maps.reshape(b, n * maps.shape[1], *maps.shape[2:]))


def classifier(features: int, hidden: int, dropout: float, n_classes: int) -> nn.Sequential:
    """The fully connected stage: flatten, ``Linear(hidden)``, ReLU, dropout, ``Linear(n_classes)``."""
    layers = (nn.Linear(features, hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(hidden, n_classes))
    return nn.Sequential(nn.Flatten(), *layers)


class TileModel(nn.Module):
    """What the classifiers of PI tiles share: their input, default window and construction for inputs."""

    input_kind: ClassVar[ModelInput] = ModelInput.PI_TILES
    default_window: ClassVar[int] = 10

    @classmethod
    def for_inputs(cls, x: torch.Tensor, window: int, **config: Any) -> TileModel:
        """A fresh model for PI tiles ``(N, n_tiles, 3, 2w, 2w)`` of windows of ``window`` steps.

        ``config`` holds further constructor arguments (e.g. a LightCNN's ``channels``).
        """
        return cls(x.shape[1], 2 * window, **config)


class TileEncoder(nn.Module):
    """ConcatCNN's image stage: one shared CNN over every PI tile, then a fusion conv over their maps.

    Each ``3 x S x S`` tile goes through the shared encoder (two 3x3 convs with padding 1, each followed by
    GroupNorm, LeakyReLU and a 2x2 max-pool) to ``channels[1] x S/4 x S/4``; the ``N`` maps are concatenated
    to ``N * channels[1]`` channels and fused by a 3x3 conv (LeakyReLU) to ``fusion`` channels. Shapes are
    derived with a dummy forward pass: :attr:`out_shape`.

    Args:
        n_images: Number of tiles ``N``.
        image_size: Tile side ``S = 2w``.
        channels: Widths of the two encoder convs (the paper fixes the second at 16).
        fusion: Channels of the fusion conv.
        groups: GroupNorm groups.
    """

    def __init__(
        self,
        n_images: int,
        image_size: int,
        channels: tuple[int, int] = (8, 16),
        fusion: int = 32,
        groups: int = 4,
    ) -> None:
        super().__init__()
        if image_size < 4:
            raise ValueError(f"image_size must be >= 4 (two 2x2 pools), got {image_size}")
        c1, c2 = channels
        self.encoder = nn.Sequential(
            nn.Conv2d(3, c1, 3, padding=1),
            nn.GroupNorm(min(groups, c1), c1),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(c1, c2, 3, padding=1),
            nn.GroupNorm(min(groups, c2), c2),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
        )
        self.fusion = nn.Sequential(nn.Conv2d(n_images * c2, fusion, 3, padding=1), nn.LeakyReLU())
        with torch.no_grad():
            dummy = torch.zeros(1, n_images, 3, image_size, image_size)
            self.out_shape = tuple(TileEncoder.forward(self, dummy).shape[1:])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Fused maps ``(B, fusion, s, s)`` of tiles ``(B, N, 3, S, S)`` (uint8 0..255 or float 0..1)."""
        return fused_maps(x, self.encoder, self.fusion)


class ConcatCNN(TileEncoder, TileModel):
    """The PI paper's contact classifier: a :class:`TileEncoder`, then two fully connected layers.

    The fused maps are flattened and classified by ``Linear(hidden)``, ReLU, dropout, ``Linear(n_classes)``.

    Args:
        n_images: Number of tiles ``N`` (18 for a quadruped's six paper signals).
        image_size: Tile side ``2w``.
        n_classes: Contact states, ``2 ** n_legs``.
        channels, fusion, groups: See :class:`TileEncoder`.
        hidden: Width of the hidden fully connected layer.
        dropout: Dropout rate of the fully connected layers.

    Example:
        >>> model = ConcatCNN(18, 20)
        >>> model(torch.zeros(2, 18, 3, 20, 20, dtype=torch.uint8)).shape
        torch.Size([2, 16])
    """

    kind = "concat_cnn"

    def __init__(
        self,
        n_images: int,
        image_size: int,
        n_classes: int = 16,
        channels: tuple[int, int] = (8, 16),
        fusion: int = 32,
        hidden: int = 128,
        dropout: float = 0.3,
        groups: int = 4,
    ) -> None:
        super().__init__(n_images, image_size, channels, fusion, groups)
        self.config = {
            "n_images": n_images, "image_size": image_size, "n_classes": n_classes,
            "channels": list(channels), "fusion": fusion, "hidden": hidden, "dropout": dropout,
            "groups": groups,
        }  # fmt: skip
        self.head = classifier(math.prod(self.out_shape), hidden, dropout, n_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(B, n_classes)`` of tiles ``(B, N, 3, S, S)`` (uint8 0..255 or float 0..1)."""
        return self.head(super().forward(x))


class LightCNN(TileModel):
    """A light PI contact classifier for CPU inference: patch convolutions, no GroupNorm, no pooling.

    Each ``3 x S x S`` tile is cut into ``patch x patch`` patches by one shared strided convolution (kernel
    and stride ``patch``, LeakyReLU) to ``channels x S/patch x S/patch``; the ``N`` maps are concatenated and
    fused by a 1x1 convolution (LeakyReLU) to ``fusion`` channels, then classified as in :class:`ConcatCNN`.
    Every layer is one matrix product, about 1.4 MFLOP a sample for a quadruped's 18 tiles of 20 x 20, some
    8 times fewer than the ConcatCNN (``benchmarks/contact_head.py`` measures both).

    Args:
        n_images: Number of tiles ``N``.
        image_size: Tile side ``2w``, a multiple of ``patch``.
        n_classes: Contact states, ``2 ** n_legs``.
        channels: Channels of the patch convolution.
        patch: Patch side (kernel and stride).
        fusion: Channels of the fusion convolution.
        hidden: Width of the hidden fully connected layer.
        dropout: Dropout rate of the fully connected layers.

    Example:
        >>> LightCNN(18, 20)(torch.zeros(2, 18, 3, 20, 20, dtype=torch.uint8)).shape
        torch.Size([2, 16])
    """

    kind = "light_cnn"

    def __init__(
        self,
        n_images: int,
        image_size: int,
        n_classes: int = 16,
        channels: int = 16,
        patch: int = 4,
        fusion: int = 32,
        hidden: int = 128,
        dropout: float = 0.3,
    ) -> None:
        super().__init__()
        if image_size % patch:
            raise ValueError(f"image_size must be a multiple of patch {patch}, got {image_size}")
        self.config = {
            "n_images": n_images, "image_size": image_size, "n_classes": n_classes, "channels": channels,
            "patch": patch, "fusion": fusion, "hidden": hidden, "dropout": dropout,
        }  # fmt: skip
        self.encoder = nn.Sequential(nn.Conv2d(3, channels, patch, stride=patch), nn.LeakyReLU())
        self.fusion = nn.Sequential(nn.Conv2d(n_images * channels, fusion, 1), nn.LeakyReLU())
        self.head = classifier(fusion * (image_size // patch) ** 2, hidden, dropout, n_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(B, n_classes)`` of tiles ``(B, N, 3, S, S)`` (uint8 0..255 or float 0..1)."""
        return self.head(fused_maps(x, self.encoder, self.fusion))


class LinCNN(nn.Module):
    """The Lin et al. 2021 contact CNN on raw windows (default 150 steps), each window z-scored per feature.

    Two blocks of 1-D convolutions over time (``features -> 64 -> 64`` and ``64 -> 128 -> 128``, kernel 3,
    ReLU, each block ending in a max-pool of 2), then fully connected ``2048 -> 512 -> n_classes``.

    Example:
        >>> LinCNN(54, 150)(torch.zeros(2, 150, 54)).shape
        torch.Size([2, 16])
    """

    kind = "lin_cnn"
    input_kind: ClassVar[ModelInput] = ModelInput.RAW_WINDOWS
    default_window: ClassVar[int] = 150

    @classmethod
    def for_inputs(cls, x: torch.Tensor, window: int, **config: Any) -> LinCNN:
        """A fresh model for raw windows ``(N, window, D)`` (``config``: further constructor arguments)."""
        return cls(x.shape[-1], window, **config)

    def __init__(self, n_features: int, window: int = 150, n_classes: int = 16, dropout: float = 0.2) -> None:
        super().__init__()
        self.config = {"n_features": n_features, "window": window, "n_classes": n_classes, "dropout": dropout}

        def block(c_in: int, c_out: int) -> list[nn.Module]:
            return [
                nn.Conv1d(c_in, c_out, 3, padding=1), nn.ReLU(),
                nn.Conv1d(c_out, c_out, 3, padding=1), nn.ReLU(), nn.MaxPool1d(2),
            ]  # fmt: skip

        self.conv = nn.Sequential(*block(n_features, 64), *block(64, 128))
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, n_features, window)).numel()
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(flat, 2048),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(2048, 512),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(512, n_classes),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits of raw windows ``(B, T, D)``, oldest step first."""
        x = (x - x.mean(dim=1, keepdim=True)) / (x.std(dim=1, keepdim=True) + 1e-6)
        return self.head(self.conv(x.transpose(1, 2)))


class WindowMLP(nn.Module):
    """An MLP on the flattened raw window, features normalized with the training set's mean and std.

    Example:
        >>> WindowMLP(54, 10)(torch.zeros(2, 10, 54)).shape
        torch.Size([2, 16])
    """

    kind = "mlp"
    input_kind: ClassVar[ModelInput] = ModelInput.RAW_WINDOWS
    default_window: ClassVar[int] = 10

    @classmethod
    def for_inputs(cls, x: torch.Tensor, window: int, **config: Any) -> WindowMLP:
        """A fresh model for raw windows ``(N, window, D)``, normalized with their mean and std.

        ``config`` holds further constructor arguments (e.g. ``hidden``).
        """
        model = cls(x.shape[-1], window, **config)
        model.normalize(x)
        return model

    def __init__(
        self,
        n_features: int,
        window: int = 10,
        n_classes: int = 16,
        hidden: tuple[int, ...] = (256, 256),
        dropout: float = 0.1,
    ) -> None:
        super().__init__()
        self.config = {
            "n_features": n_features, "window": window, "n_classes": n_classes, "hidden": list(hidden),
            "dropout": dropout,
        }  # fmt: skip
        self.register_buffer("mean", torch.zeros(n_features))
        self.register_buffer("std", torch.ones(n_features))
        layers: list[nn.Module] = [nn.Flatten()]
        width = n_features * window
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU(), nn.Dropout(dropout)]
            width = h
        self.net = nn.Sequential(*layers, nn.Linear(width, n_classes))

    def normalize(self, x: torch.Tensor) -> None:
        """Set the feature mean and std from training windows ``(N, T, D)``."""
        flat = x.reshape(-1, x.shape[-1]).double()
        self.mean.copy_(flat.mean(0).float())
        self.std.copy_(flat.std(0).float().clamp_min(1e-6))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits of raw windows ``(B, T, D)``."""
        return self.net((x - self.mean) / self.std)


ContactModel = ConcatCNN | LightCNN | LinCNN | WindowMLP
"""A learned contact classifier."""

MODELS: dict[str, type[ContactModel]] = {m.kind: m for m in (ConcatCNN, LightCNN, LinCNN, WindowMLP)}
"""Model classes by kind, as saved in a model card."""


def get_model(kind: str) -> type[ContactModel]:
    """The model class of ``kind``; an unknown kind lists the valid ones."""
    if kind not in MODELS:
        raise ValueError(f"unknown model kind {kind!r}; expected one of {list(MODELS)}")
    return MODELS[kind]


def build_model(kind: str, config: Mapping[str, Any]) -> nn.Module:
    """The model of ``kind`` with the constructor arguments ``config`` (as saved in its card)."""
    return get_model(kind)(**{k: tuple(v) if isinstance(v, list) else v for k, v in config.items()})


@torch.inference_mode()
def batched_logits(model: nn.Module, x: torch.Tensor, batch_size: int = 1024) -> torch.Tensor:
    """``model(x)`` in batches of ``batch_size``, without gradients (the model's mode left as it is)."""
    return torch.cat([model(x[i : i + batch_size]) for i in range(0, len(x), batch_size)])


def predict_logits(model: nn.Module, x: torch.Tensor, batch_size: int = 1024) -> torch.Tensor:
    """Logits of ``x`` in evaluation mode (the model is left in it), in batches, without gradients."""
    model.eval()
    return batched_logits(model, x, batch_size)


def contact_probabilities(logits: torch.Tensor, n_legs: int = 4, temperature: float = 1.0) -> torch.Tensor:
    """Per-foot contact probabilities ``(B, n_legs)``: marginals of the softmax over the states.

    The logits are divided by ``temperature`` first (a card's, fitted on its validation split); the sums
    are clipped to [0, 1], which float rounding can pass by 1e-7.

    Example:
        >>> p = contact_probabilities(torch.full((1, 16), -30.0).index_fill(1, torch.tensor([9]), 30.0))
        >>> p.round().tolist()
        [[1.0, 0.0, 0.0, 1.0]]
    """
    if temperature != 1.0:
        logits = logits / temperature
    probs = torch.softmax(logits, dim=-1)
    contacts = state_contacts(np.arange(probs.shape[-1]), n_legs)  # (n_states, n_legs), the one bit order
    return (probs @ torch.as_tensor(contacts, dtype=probs.dtype, device=probs.device)).clamp(0.0, 1.0)
