"""A Stable-Baselines3 features extractor for PI observations.

SB3's ``NatureCNN`` (behind ``CnnPolicy`` and ``MultiInputPolicy``) needs images of at least 36 x 36; PIs are
20 x 20 per leg. :class:`PIExtractor` cuts every PI image into its ``2w x 2w`` tiles (a quadruped's leg
images into four), runs one shared small CNN over all of them and fuses their maps as the ConcatCNN contact
head does, and concatenates the result with an MLP over the observation's vector keys (``contact``,
``proprio``, commands).
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from ..contact.models import TileEncoder


def _split(space: spaces.Dict) -> tuple[list[str], list[str], int]:
    """Image keys, vector keys and the tile side of a PI observation space; a clear error otherwise."""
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
            raise ValueError(
                f"PIExtractor takes uint8 images (3, H, W) and float vectors; {key!r} has shape "
                f"{sub.shape} and dtype {sub.dtype}"
            )
    if not images:
        raise ValueError(f"PIExtractor needs at least one PI image; the observation has only {vectors}")
    side = min(min(space[k].shape[1:]) for k in images)
    for key in images:
        h, w = space[key].shape[1:]
        if h % side or w % side or side < 4:
            raise ValueError(
                f"PI image {key!r} of shape {space[key].shape} is not a grid of {side} x {side} tiles (the "
                "side of the smallest image)"
            )
    return images, vectors, side


class PIExtractor(BaseFeaturesExtractor):
    """Features of a PI ``Dict`` observation: a shared tile CNN over the images, an MLP over the vectors.

    Args:
        observation_space: A ``Dict`` of uint8 ``(3, H, W)`` PI images (leg grids are cut into ``2w x 2w``
            tiles) and optional float vectors (1-D, or 2-D such as stacked frames, flattened).
        features_dim: Width of the image features (a linear layer with ReLU after the fusion conv).
        vector_dim: Width of the MLP over the concatenated vector keys (if there are any).
        channels, fusion: Widths of the tile CNN and of the fusion conv (see ``TileEncoder``).
        contact_head: Initialise the tile CNN from a pretrained contact head's encoder (a bundled head's name,
            a saved model directory); its widths are used.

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
        channels: tuple[int, int] = (8, 16),
        fusion: int = 32,
        contact_head: str | Path | None = None,
    ) -> None:
        super().__init__(observation_space, features_dim=1)
        self.image_keys, self.vector_keys, self.side = _split(observation_space)
        self.grids = {
            k: (observation_space[k].shape[1] // self.side, observation_space[k].shape[2] // self.side)
            for k in self.image_keys
        }
        pretrained = None
        if contact_head is not None:
            from ..contact.head import load_model

            pretrained, card = load_model(contact_head)
            channels = tuple(card["model"]["config"]["channels"])
        n_tiles = sum(r * c for r, c in self.grids.values())
        self.tiles = TileEncoder(n_tiles, self.side, channels, fusion)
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
        features = self.image_head(self.tiles(self._tiles(observations)))
        if self.vector is None:
            return features
        vectors = torch.cat([observations[k].flatten(1).float() for k in self.vector_keys], dim=1)
        return torch.cat([features, self.vector(vectors)], dim=1)
