"""A Stable-Baselines3 features extractor for PI observations.

SB3's ``NatureCNN`` (behind ``CnnPolicy`` and ``MultiInputPolicy``) needs images of at least 36 x 36; PIs are
20 x 20 per leg. :class:`PIExtractor` cuts every PI image into its ``2w x 2w`` tiles (a quadruped's leg
images into four), runs one shared small encoder over all of them, fuses their maps in a fixed tile order
(signal, then leg) as the ConcatCNN contact head does, and concatenates the result with an MLP over the
observation's vector keys (``contact``, ``proprio``, commands). The default encoder, :class:`PatchEncoder`,
is built for CPU training (see ``benchmarks/extractors.py``); ``encoder="concat"`` is the contact head's
:class:`~pi_gym.contact.models.TileEncoder`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F

from ..contact.models import TileEncoder
from ..signals import SIGNALS


class PatchEncoder(nn.Module):
    """A fast tile encoder: one shared patch embedding per tile, then a fusion layer over every tile's maps.

    Every tile is cut into ``patch x patch`` patches and one linear map with ReLU, shared by every tile of
    every image, embeds each patch in ``channels`` features, giving a ``channels x S/patch x S/patch`` map
    per tile. At every patch position the ``N`` tiles' features are concatenated in tile order (image key,
    then the tiles of its grid row-major) and fused by a linear layer with ReLU to ``fusion`` features: the
    ConcatCNN's fusion of the stacked tile maps, with a 1x1 instead of a 3x3 kernel. As a tile side is a
    multiple of ``patch``, no patch crosses a tile border, so the embedding runs as one stride-``patch``
    convolution over each whole image and the images are never cut. No normalization, pooling or 3x3
    convolution: the costs that dominate a ConcatCNN on a CPU (``docs/performance.md``).

    Args:
        grids: Tile grid ``(rows, cols)`` of every image key, in fusion order.
        tile: Tile side ``S``, a multiple of ``patch``.
        channels: Features per patch and tile.
        fusion: Features per patch position after fusion.
        patch: Patch side; by default a quarter of the tile side (half a PI quadrant: 5 for the default
            window of 10), or half of it where the tile side is not a multiple of 4, so that no patch
            crosses the border between a PI's four sub-images.

    Example:
        >>> encoder = PatchEncoder({"joint_pos": (2, 2), "base_ang_vel": (1, 1)}, 20)
        >>> encoder.out_shape
        (16, 16)
        >>> images = {"joint_pos": torch.zeros(2, 3, 40, 40), "base_ang_vel": torch.zeros(2, 3, 20, 20)}
        >>> encoder(images).shape
        torch.Size([2, 16, 16])
    """

    def __init__(
        self,
        grids: Mapping[str, tuple[int, int]],
        tile: int,
        channels: int = 16,
        fusion: int = 16,
        patch: int | None = None,
    ) -> None:
        super().__init__()
        patch = patch or (tile // 4 if tile % 4 == 0 else tile // 2)
        if patch < 1 or tile % patch:
            raise ValueError(f"the tile side {tile} must be a multiple of patch, got patch={patch}")
        self.grids, self.grid = dict(grids), tile // patch
        self.embed = nn.Conv2d(3, channels, patch, stride=patch)
        n_tiles = sum(rows * cols for rows, cols in self.grids.values())
        self.fusion = nn.Sequential(nn.Linear(n_tiles * channels, fusion), nn.ReLU())
        self.out_shape = (self.grid * self.grid, fusion)

    def forward(self, images: Mapping[str, torch.Tensor], scale: float = 1.0) -> torch.Tensor:
        """Fused features ``(B, (S/patch)^2, fusion)`` of float images ``(B, 3, rows*S, cols*S)``.

        ``scale`` multiplies the pixels (``1 / 255`` for raw pixel values); it is applied to the embedding's
        weights, which is the same and costs nothing.
        """
        g, maps = self.grid, []
        weight = self.embed.weight * scale if scale != 1.0 else self.embed.weight
        for key, (rows, cols) in self.grids.items():
            x = torch.relu(F.conv2d(images[key], weight, self.embed.bias, stride=self.embed.stride))
            b, c = x.shape[:2]
            maps.append(x.reshape(b, c, rows, g, cols, g).permute(0, 3, 5, 2, 4, 1).reshape(b, g * g, -1))
        return self.fusion(torch.cat(maps, dim=2))


ENCODERS = ("patch", "concat")
"""Tile encoders of :class:`PIExtractor`: :class:`PatchEncoder` (``patch``, the default) and the ConcatCNN
contact head's :class:`~pi_gym.contact.models.TileEncoder` (``concat``)."""


def tile_grids(
    space: spaces.Dict, keys: list[str], tile: int | None = None
) -> tuple[int, dict[str, tuple[int, int]]]:
    """The tile side of the PI images ``keys`` of ``space`` and each image's grid of tiles ``(rows, cols)``.

    The side is ``tile`` (``2 * window``) where given, else that of a trunk signal's image (one tile), else,
    for images that are no pi-gym signal, the smallest image side. Leg grids without a trunk image do not
    say their side (a 2 x 2 grid would read as one tile): they need ``tile``.

    Raises:
        ValueError: For leg grids without a trunk image or ``tile``, or an image that is no grid of tiles.

    Example:
        >>> import pi_gym
        >>> space = pi_gym.make("Ant-v5", signals=("joint_pos", "base_ang_vel")).observation_space
        >>> tile_grids(space, ["joint_pos", "base_ang_vel"])
        (20, {'joint_pos': (2, 2), 'base_ang_vel': (1, 1)})
    """
    if tile is None:
        trunk = [k for k in keys if k in SIGNALS and not SIGNALS[k].per_leg]
        legs = [k for k in keys if k in SIGNALS and SIGNALS[k].per_leg]
        if legs and not trunk:
            raise ValueError(
                f"the leg grids {legs} come without a trunk image to give their tiles' side: pass tile=2 * "
                "window (policy_kwargs={'features_extractor_kwargs': {'tile': ...}})"
            )
        tile = min(min(space[k].shape[1:]) for k in trunk or keys)
    if not isinstance(tile, int | np.integer) or tile < 4:
        raise ValueError(f"a PI tile's side is an integer >= 4 (2 * window), got {tile!r}")
    for key in keys:
        h, w = space[key].shape[1:]
        if h % tile or w % tile:
            raise ValueError(
                f"PI image {key!r} of shape {space[key].shape} is no grid of {tile} x {tile} tiles"
            )
    return tile, {k: (space[k].shape[1] // tile, space[k].shape[2] // tile) for k in keys}


def _split(space: spaces.Dict) -> tuple[list[str], list[str]]:
    """Image keys and vector keys of a PI observation space; a clear error otherwise."""
    if not isinstance(space, spaces.Dict):
        raise ValueError(f"PIExtractor takes a Dict observation space of PI images, got {space}")
    images, vectors = [], []
    for key, sub in space.spaces.items():
        if not isinstance(sub, spaces.Box):
            raise ValueError(f"PIExtractor takes Box entries; {key!r} is {sub}")
        if sub.dtype == np.uint8 and len(sub.shape) == 3:
            if sub.shape[0] != 3:
                raise ValueError(f"PI image {key!r} must be channel-first (3, H, W), got shape {sub.shape}")
            images.append(key)
        elif len(sub.shape) in (1, 2) and np.issubdtype(sub.dtype, np.floating):
            vectors.append(key)
        else:
            hint = (
                " (a VecNormalize normalizes images too unless given norm_obs_keys=[the vector keys])"
                if len(sub.shape) == 3 and np.issubdtype(sub.dtype, np.floating)
                else ""
            )
            raise ValueError(
                f"PIExtractor takes uint8 images (3, H, W) and float vectors; {key!r} has shape "
                f"{sub.shape} and dtype {sub.dtype}{hint}"
            )
    if not images:
        raise ValueError(f"PIExtractor needs at least one PI image; the observation has only {vectors}")
    return images, vectors


class PIExtractor(BaseFeaturesExtractor):
    """Features of a PI ``Dict`` observation: a shared tile encoder over the images, an MLP over the vectors.

    Args:
        observation_space: A ``Dict`` of uint8 ``(3, H, W)`` PI images (leg grids are cut into ``2w x 2w``
            tiles) and optional float vectors (1-D, or 2-D such as stacked frames, flattened).
        features_dim: Width of the image features (a linear layer with ReLU after the fusion).
        vector_dim: Width of the MLP over the concatenated vector keys (if there are any).
        encoder: One of :data:`ENCODERS`: ``"patch"`` (:class:`PatchEncoder`, the default) or ``"concat"``
            (the contact head's ``TileEncoder``, the default when ``contact_head`` is given).
        channels: Widths of the tile encoder: ``(16,)`` for ``patch``, ``(8, 16)`` for ``concat``.
        fusion: Width of the fusion layer: 16 for ``patch``, 32 for ``concat``.
        patch: Patch side of the ``patch`` encoder (see :class:`PatchEncoder`).
        contact_head: Initialise a ``concat`` encoder from a pretrained contact head's encoder (a bundled
            head's name, a saved model directory); its widths are used.
        image_scale: Factor applied to the image pixels: 1 where the policy has scaled them to [0, 1] (SB3's
            ``normalize_images=True``), ``1 / 255`` for raw pixel values (what :class:`PIPolicy` passes: it
            skips SB3's per-key image preprocessing, a measurable cost at PPO's rate of forward passes).
        tile: The tiles' side, ``2 * window``; by default a trunk image's (:func:`tile_grids`), which leg
            grids alone do not give.

    Example:
        >>> import pi_gym
        >>> env = pi_gym.make("Ant-v5")
        >>> extractor = PIExtractor(env.observation_space)
        >>> extractor.features_dim
        256
    """

    def __init__(
        self,
        observation_space: gym.spaces.Dict,
        features_dim: int = 256,
        vector_dim: int = 64,
        encoder: str | None = None,
        channels: tuple[int, ...] | None = None,
        fusion: int | None = None,
        patch: int | None = None,
        contact_head: str | Path | None = None,
        image_scale: float = 1.0,
        tile: int | None = None,
    ) -> None:
        super().__init__(observation_space, features_dim=1)
        self.image_scale = image_scale
        encoder = encoder or ("concat" if contact_head is not None else "patch")
        if encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {list(ENCODERS)}, got {encoder!r}")
        if contact_head is not None and encoder != "concat":
            raise ValueError(f"a contact head initialises the 'concat' encoder, not {encoder!r}")
        self.image_keys, self.vector_keys = _split(observation_space)
        self.side, self.grids = tile_grids(observation_space, self.image_keys, tile)
        self.encoder = encoder
        if encoder == "patch":
            widths = (*(channels or (16,)), fusion or 16)
            self.tiles: nn.Module = PatchEncoder(self.grids, self.side, *widths, patch)
        else:
            n_tiles = sum(r * c for r, c in self.grids.values())
            pretrained = None
            if contact_head is not None:
                from ..contact.head import load_model

                pretrained, card = load_model(contact_head)
                if card.model.kind != "concat_cnn":
                    raise ValueError(
                        f"the 'concat' encoder starts from a ConcatCNN contact head; {card.name!r} is a "
                        f"{card.model.kind}: use 'b2-concat' or a ConcatCNN of your own"
                    )
                channels = tuple(card.model.config["channels"])
            self.tiles = TileEncoder(n_tiles, self.side, channels or (8, 16), fusion or 32)
            if pretrained is not None:
                self.tiles.encoder.load_state_dict(pretrained.encoder.state_dict())
        self.image_head = nn.Sequential(
            nn.Flatten(), nn.Linear(math.prod(self.tiles.out_shape), features_dim), nn.ReLU()
        )
        n_vector = sum(math.prod(observation_space[k].shape) for k in self.vector_keys)
        self.vector = nn.Sequential(nn.Linear(n_vector, vector_dim), nn.ReLU()) if n_vector else None
        with torch.no_grad():  # the output width, from a dummy forward pass
            sample = {k: torch.as_tensor(v[None]).float() for k, v in observation_space.sample().items()}
            self._features_dim = int(self.forward(sample).shape[1])

    def _tiles(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Every image cut into its tiles, row-major: ``(B, n_tiles, 3, side, side)``."""
        s, tiles = self.side, []
        for key in self.image_keys:
            x = observations[key]
            rows, cols = self.grids[key]
            x = x.reshape(x.shape[0], 3, rows, s, cols, s).permute(0, 2, 4, 1, 3, 5)
            tiles.append(x.reshape(x.shape[0], rows * cols, 3, s, s))
        return torch.cat(tiles, dim=1)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Features ``(B, features_dim [+ vector_dim])`` of a batch of observations."""
        if self.encoder == "patch":
            maps = self.tiles(observations, self.image_scale)
        else:
            tiles = self._tiles(observations)
            maps = self.tiles(tiles * self.image_scale if self.image_scale != 1.0 else tiles)
        features = self.image_head(maps)
        if self.vector is None:
            return features
        vectors = torch.cat([observations[k].flatten(1).float() for k in self.vector_keys], dim=1)
        return torch.cat([features, self.vector(vectors)], dim=1)


class TemporalCNN(BaseFeaturesExtractor):
    """Features of a window of stacked vector observations: a temporal 1-D CNN (RMA's adaptation module).

    The observation is what SB3's ``VecFrameStack`` makes of a vector (or ``Dict`` of vectors) observation:
    each key holds its last ``window`` frames, oldest first, concatenated. Every step's frame (all keys side
    by side) is embedded by a linear layer with ReLU, then two 1-D convolutions over time (kernel 3, no
    padding, ReLU) and a linear layer with ReLU map the window to ``features_dim`` features: the shape of
    RMA's adaptation module (Kumar et al. 2021) for a window of 10 rather than 50 steps.

    Args:
        observation_space: The stacked observation space (a ``Box`` or a ``Dict`` of 1-D ``Box``es).
        window: Frames per key, as stacked (at least 5, for the two kernels of 3).
        embed: Width of each step's embedding, and the convolutions' channels.
        features_dim: Width of the output.

    Example:
        >>> space = spaces.Box(-1.0, 1.0, (10 * 6,))
        >>> extractor = TemporalCNN(space, window=10)
        >>> extractor(torch.zeros(2, 60)).shape
        torch.Size([2, 64])
    """

    def __init__(
        self, observation_space: gym.Space, window: int, embed: int = 32, features_dim: int = 64
    ) -> None:
        super().__init__(observation_space, features_dim)
        boxes = (
            dict(observation_space.spaces)
            if isinstance(observation_space, spaces.Dict)
            else {None: observation_space}
        )
        if window < 5:
            raise ValueError(
                f"TemporalCNN needs a window of at least 5 steps (two kernels of 3), got {window}"
            )
        for key, box in boxes.items():
            if len(box.shape) != 1 or box.shape[0] % window:
                raise ValueError(
                    f"TemporalCNN takes frames stacked by VecFrameStack: {key or 'the observation'} has "
                    f"shape {box.shape}, not a multiple of the window {window}"
                )
        self.keys, self.window = list(boxes), window
        width = sum(box.shape[0] // window for box in boxes.values())
        self.embed = nn.Sequential(nn.Linear(width, embed), nn.ReLU())
        self.convolutions = nn.Sequential(
            nn.Conv1d(embed, embed, 3), nn.ReLU(), nn.Conv1d(embed, embed, 3), nn.ReLU(), nn.Flatten()
        )
        self.head = nn.Sequential(nn.Linear(embed * (window - 4), features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor | dict[str, torch.Tensor]) -> torch.Tensor:
        """Features ``(B, features_dim)`` of a batch of stacked observations."""
        parts = [observations] if self.keys == [None] else [observations[k] for k in self.keys]
        frames = torch.cat([x.reshape(x.shape[0], self.window, -1) for x in parts], dim=2)  # (B, T, width)
        return self.head(self.convolutions(self.embed(frames).transpose(1, 2)))
