"""The single-env PI wrapper: :class:`PIObservation`."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from .config import EncodingConfig
from .encoder import BatchEncoder
from .proprio import prepare_extraction

_NOT_DONE = np.zeros(1, dtype=bool)


def _batch(obs: Any) -> Any:
    """One observation as a batch of one."""
    return {k: np.asarray(v)[None] for k, v in obs.items()} if isinstance(obs, dict) else obs[None]


class PIObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Observation wrapper that turns a legged robot's proprioception into streaming Proprioceptive Images.

    The observation is a ``Dict`` with one ``Box(0, 255, (3, rows*2w, cols*2w), uint8)`` per leg signal
    (a quadruped's legs tiled ``LF RF / LH RH``) and one ``Box(0, 255, (3, 2w, 2w), uint8)`` per trunk signal,
    plus the raw sample under ``"proprio"`` when ``include_proprio``, per-foot contact probabilities
    ``Box(0, 1, (n_legs,), float32)`` under ``"contact"`` when ``contact_head`` is given, and the env's own
    entries named by ``passthrough`` unchanged. At reset every window is filled with the first sample; each
    step appends one.

    Args:
        env: Any legged environment (see :class:`ProprioObservation`), or one with a ProprioObservation
            among its wrappers that keep its observations (then the extraction settings are its own:
            ``config`` may leave them unset or repeat them).
        config: The settings, :class:`~pi_gym.EncodingConfig`: window, signals, bounds, contact head, ...
        **settings: The fields of :class:`~pi_gym.EncodingConfig` as keywords (``window=5``), instead of
            ``config``.

    Example:
        >>> import gymnasium as gym
        >>> env = PIObservation(gym.make("Ant-v5"))
        >>> obs, info = env.reset(seed=0)
        >>> obs["joint_pos"].shape, obs["base_ang_vel"].shape
        ((3, 40, 40), (3, 20, 20))
    """

    def __init__(self, env: gym.Env, *, config: EncodingConfig | None = None, **settings: Any) -> None:
        config = EncodingConfig.build(config, **settings)
        gym.utils.RecordConstructorArgs.__init__(self, config=config)
        env, config = prepare_extraction(env, config)
        gym.Wrapper.__init__(self, env)
        self.layout, self.bounds = env.get_wrapper_attr("layout"), env.get_wrapper_attr("bounds")
        self.encoder = BatchEncoder(env.observation_space, self.layout, self.bounds, 1, config=config)
        """The encoding stage: histories and images (:class:`~pi_gym.wrappers.encoder.BatchEncoder`)."""
        self.config, self.contact_head = self.encoder.config, self.encoder.contact_head
        self.observation_space = self.encoder.single_observation_space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray], dict[str, Any]]:
        """Reset the env; every window starts filled with the first sample."""
        obs, info = self.env.reset(seed=seed, options=options)
        return {k: v[0] for k, v in self.encoder.reset(_batch(obs)).items()}, info

    def step(self, action: Any) -> tuple[dict[str, NDArray], SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env and append its sample to the windows."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        pi, _ = self.encoder.step(_batch(obs), _NOT_DONE)
        return {k: v[0] for k, v in pi.items()}, reward, terminated, truncated, info
