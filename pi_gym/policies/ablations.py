"""Controls that tell whether the layout of a PI matters to a policy: the same images, their places shuffled.

A PI places every signal and leg in a fixed tile (:mod:`pi_gym.encoding`); a network that reads the layout
knows which tile is which leg's which signal. :class:`ShuffledTiles` moves the tiles of every sample to new
places, drawn anew for each sample, so a policy sees the same pixels with no layout: what it still learns
comes from the tiles' contents alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from .extractors import tile_grids


class ShuffledTiles(VecEnvWrapper):
    """PI observations whose tiles trade places at random, anew in every sample (and terminal observation).

    Every uint8 image key ``(3, H, W)`` of the ``Dict`` observation is cut into its square tiles
    (:func:`~pi_gym.policies.extractors.tile_grids`: a quadruped's leg images into four, its IMU images are
    one each); each sample's tiles are permuted across all images, keys and positions together. Vector keys
    pass unchanged.

    Args:
        venv: A ``VecEnv`` of PI observations (e.g. :func:`pi_gym.sb3.make_sb3_vec_env`).
        seed: Seed of the permutations.
        tile: The tiles' side, ``2 * window`` (by default a trunk image's).

    Example:
        >>> from pi_gym.sb3 import make_sb3_vec_env
        >>> venv = ShuffledTiles(make_sb3_vec_env("Ant-v5", 2), seed=0)
        >>> venv.reset()["joint_pos"].shape
        (2, 3, 40, 40)
    """

    def __init__(self, venv: VecEnv, seed: int = 0, tile: int | None = None) -> None:
        super().__init__(venv)
        space = venv.observation_space
        self.keys = [k for k, sub in space.spaces.items() if sub.dtype == np.uint8 and len(sub.shape) == 3]
        if not self.keys:
            raise ValueError(
                f"ShuffledTiles needs PI images (uint8, (3, H, W)); the observation has {list(space.spaces)}"
            )
        self.side, self.grids = tile_grids(space, self.keys, tile)
        self.rng = np.random.default_rng(seed)

    def shuffle(self, obs: dict[str, NDArray]) -> dict[str, NDArray]:
        """A batch of observations ``(B, ...)`` with every sample's tiles permuted."""
        s, tiles = self.side, []
        for key in self.keys:
            x = obs[key]
            rows, cols = self.grids[key]
            tiles.append(
                x.reshape(len(x), 3, rows, s, cols, s)
                .transpose(0, 2, 4, 1, 3, 5)
                .reshape(len(x), -1, 3, s, s)
            )
        stacked = np.concatenate(tiles, axis=1)  # (B, tiles, 3, s, s)
        order = np.argsort(self.rng.random(stacked.shape[:2]), axis=1)
        stacked = np.take_along_axis(stacked, order[:, :, None, None, None], axis=1)
        out, start = dict(obs), 0
        for key in self.keys:
            rows, cols = self.grids[key]
            block = stacked[:, start : start + rows * cols]
            start += rows * cols
            out[key] = (
                block.reshape(len(block), rows, cols, 3, s, s)
                .transpose(0, 3, 1, 4, 2, 5)
                .reshape(obs[key].shape)
            )
        return out

    def reset(self) -> dict[str, NDArray]:
        """Reset every sub-environment; shuffled first observations."""
        return self.shuffle(self.venv.reset())

    def step_wait(self) -> tuple[dict[str, NDArray], NDArray, NDArray, list[dict[str, Any]]]:
        """Step every sub-environment; shuffled observations, terminal ones too."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            final = info.get("terminal_observation")
            if final is not None:
                info["terminal_observation"] = {
                    k: v[0] for k, v in self.shuffle({k: v[None] for k, v in final.items()}).items()
                }
        return self.shuffle(obs), rewards, dones, infos
