"""The vector PI wrapper: :class:`PIVectorObservation`, every sub-environment encoded in one batched call."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv, VectorWrapper
from numpy.typing import NDArray

from ..config import EncodingConfig
from ..encoder import BatchEncoder, extracts, sub_env_config
from ..proprio import ProprioObservation, check_kept_observations, prepare_extraction


def _extracting(env: VectorEnv, config: EncodingConfig) -> tuple[VectorEnv, EncodingConfig]:
    """``env`` if its sub-environments yield proprioception, else a SyncVectorEnv of them that extracts.

    The sub-environments of a plain ``SyncVectorEnv`` are reached and wrapped, all sharing the extraction
    resolved on the first (and the contact head, made for its robot), which ``config`` is returned with.
    A vector env with wrappers (``RecordEpisodeStatistics``) is asked through the one it wraps.
    """
    if not callable(getattr(env.unwrapped, "call", None)):
        raise ValueError(
            f"{env.unwrapped!r} has no call(), through which the PIs ask each sub-environment for its "
            "layout: use a Gymnasium SyncVectorEnv or AsyncVectorEnv"
        )
    if extracts(env.unwrapped.call):
        check_kept_observations(
            env,
            env.single_observation_space,
            env.unwrapped.single_observation_space,
            "sub-environments in it",
        )
        return env, config
    if not isinstance(env, SyncVectorEnv):
        raise ValueError(
            f"the sub-environments of {env!r} do not yield proprioception, and only a plain SyncVectorEnv's "
            "can be reached from this process: use pi_gym.make_vec(env_id, num_envs, "
            "vectorization_mode='async'), which extracts inside each worker"
        )
    first, config = prepare_extraction(env.envs[0], config)
    wrapped = [first, *(ProprioObservation(e, **config.extraction) for e in env.envs[1:])]
    extracting = SyncVectorEnv(
        [lambda e=e: e for e in wrapped], copy=env.copy, autoreset_mode=env.metadata["autoreset_mode"],
        observation_mode=env.observation_mode if isinstance(env.observation_mode, str) else "same",
    )  # fmt: skip
    extracting.spec = env.spec
    return extracting, config


class PIVectorObservation(VectorWrapper):
    """Proprioceptive Images for a Gymnasium vector env, all sub-environments encoded in one batched call.

    ``env`` is either a vector env whose sub-environments yield raw samples (each wrapped in
    :class:`ProprioObservation`, as :func:`pi_gym.make_vec` does, so that extraction runs in the workers
    and only encoding in this process), or a plain ``SyncVectorEnv`` such as ``gym.make_vec("Ant-v5", 2)``,
    whose sub-environments this wrapper reaches and wraps itself (with the extraction settings of
    ``config``, resolved once and shared by all).
    An async vector env of unwrapped envs is refused: use :func:`pi_gym.make_vec`.

    Autoreset (see :class:`~pi_gym.wrappers.encoder.BatchEncoder`): in Gymnasium's default next-step mode a
    sub-environment's history restarts from its reset observation on the step after it ended, and no
    other's does; in same-step mode its final PI observation is put in ``info["final_obs"]``.
    ``reset(options={"reset_mask": mask})`` restarts only the masked histories.

    Args:
        env: The vector env.
        config: The settings (:class:`~pi_gym.EncodingConfig`, as for :class:`~pi_gym.PIObservation`); with
            sub-environments that already extract, its extraction fields are theirs: unset or the same. A
            contact head adds per-foot contact probabilities, all sub-environments in one batched call.
        **settings: The fields of :class:`~pi_gym.EncodingConfig` as keywords, instead of ``config``.

    Example:
        >>> import gymnasium as gym
        >>> obs, info = PIVectorObservation(gym.make_vec("Ant-v5", num_envs=2)).reset(seed=0)
        >>> obs["foot_pos"].shape
        (2, 3, 40, 40)
    """

    def __init__(self, env: VectorEnv, *, config: EncodingConfig | None = None, **settings: Any) -> None:
        env, config = _extracting(env, EncodingConfig.build(config, **settings))
        super().__init__(env)
        base = self.env.unwrapped
        self.layout, config = sub_env_config(base.call, base.get_attr, config, "vector env")
        self.bounds = config.bounds
        self.encoder = BatchEncoder(
            self.env.single_observation_space, self.layout, self.bounds, self.num_envs, config=config,
            autoreset_mode=self.env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP),
        )  # fmt: skip
        """The encoding stage: histories and images (:class:`~pi_gym.wrappers.encoder.BatchEncoder`)."""
        self.config, self.contact_head = self.encoder.config, self.encoder.contact_head
        self.single_observation_space = self.encoder.single_observation_space
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray], dict[str, Any]]:
        """Reset the sub-environments (only those in ``options["reset_mask"]`` if given)."""
        mask = None if options is None else options.get("reset_mask")  # read first: the env pops it
        obs, info = self.env.reset(seed=seed, options=options)
        return self.encoder.reset(obs, mask), info

    def step(self, actions: Any) -> tuple[dict[str, NDArray], NDArray, NDArray, NDArray, dict[str, Any]]:
        """Step every sub-environment and encode all of them in one call."""
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        pi, finals = self.encoder.step(obs, np.logical_or(terminated, truncated), info.get("final_obs"))
        if finals:
            info["final_obs"] = np.array([finals.get(i) for i in range(self.num_envs)], dtype=object)
        return pi, rewards, terminated, truncated, info
