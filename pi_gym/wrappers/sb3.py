"""Stable-Baselines3 ``VecEnv`` wrapper: workers extract proprioception, the main process encodes PIs.

This module imports stable-baselines3 (and so torch); the other wrappers do not. ``pi_gym.sb3`` re-exports it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from typing import Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from .config import EncodingConfig, check_num_envs, closed_on_error
from .encoder import BatchEncoder, sub_env_config
from .proprio import ProprioObservation, probe_extraction

__all__ = ["PIVecEnv", "make_sb3_vec_env", "monitored_proprio_env"]


class PIVecEnv(VecEnvWrapper):
    """PI observations for an SB3 ``VecEnv`` whose sub-environments are :class:`~pi_gym.ProprioObservation`.

    Every step encodes all sub-environments in one batched call. When a sub-environment's episode ends, SB3
    has already reset it: its history restarts from the new episode's first sample, and
    ``infos[i]["terminal_observation"]`` holds the PI observation of the episode's last window (for
    bootstrapping); :class:`~pi_gym.wrappers.encoder.BatchEncoder` does both, in its same-step mode.

    Args:
        venv: e.g. ``SubprocVecEnv([lambda: ProprioObservation(gym.make("Ant-v5")), ...])``.
        config: The settings (:class:`~pi_gym.EncodingConfig`); its extraction fields are the
            sub-environments': unset or the same. A contact head of PIs needs the sub-environments to use its
            bounds, as :func:`make_sb3_vec_env` arranges.
        **settings: The fields of :class:`~pi_gym.EncodingConfig` as keywords, instead of ``config``.

    Example:
        >>> from stable_baselines3.common.vec_env import DummyVecEnv
        >>> venv = PIVecEnv(DummyVecEnv([lambda: ProprioObservation(gym.make("Ant-v5"))] * 2))
        >>> venv.reset()["joint_vel"].shape
        (2, 3, 40, 40)
    """

    def __init__(self, venv: VecEnv, *, config: EncodingConfig | None = None, **settings: Any) -> None:
        config = EncodingConfig.build(config, **settings)
        self.layout, config = sub_env_config(venv.env_method, venv.get_attr, config, "VecEnv")
        self.bounds = config.bounds
        self.encoder = BatchEncoder(
            venv.observation_space, self.layout, self.bounds, venv.num_envs, config=config,
            autoreset_mode=AutoresetMode.SAME_STEP,
        )  # fmt: skip
        """The encoding stage: histories and images (:class:`~pi_gym.wrappers.encoder.BatchEncoder`)."""
        self.config, self.contact_head = self.encoder.config, self.encoder.contact_head
        super().__init__(venv, observation_space=self.encoder.single_observation_space)

    def reset(self) -> dict[str, NDArray]:
        """Reset every sub-environment; every history starts from its first sample."""
        return self.encoder.reset(self.venv.reset())

    def step_wait(self) -> tuple[dict[str, NDArray], NDArray, NDArray, list[dict[str, Any]]]:
        """Collect the step of every sub-environment and encode them in one call."""
        obs, rewards, dones, infos = self.venv.step_wait()
        pi, finals = self.encoder.step(obs, dones, [info.get("terminal_observation") for info in infos])
        for i, final in finals.items():
            infos[i]["terminal_observation"] = final
        return pi, rewards, dones, infos


def monitored_proprio_env(
    env_id: str, env_kwargs: Mapping[str, Any], extraction: Mapping[str, Any]
) -> gym.Env:
    """One SB3 sub-environment: ``ProprioObservation`` of ``env_id``, episode returns recorded by ``Monitor``.

    ``extraction`` holds the keywords of :class:`~pi_gym.ProprioObservation` shared by every sub-environment
    (:attr:`~pi_gym.EncodingConfig.extraction` of a config from
    :func:`~pi_gym.wrappers.proprio.prepare_extraction`), so that all of them read the same signals.

    Example:
        >>> env = monitored_proprio_env("Ant-v5", {}, {})
        >>> env.observation_space.shape  # the six signals of the Ant's four legs and trunk
        (54,)
    """
    return Monitor(ProprioObservation(gym.make(env_id, **env_kwargs), **extraction))


def make_sb3_vec_env(
    env_id: str,
    n_envs: int,
    *,
    config: EncodingConfig | None = None,
    vec_env_cls: type[DummyVecEnv] | type[SubprocVecEnv] = DummyVecEnv,
    vec_env_kwargs: dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    **settings: Any,
) -> PIVecEnv:
    """An SB3 ``VecEnv`` of ``env_id`` with PI observations; the extraction resolved once, shared by all.

    Takes the arguments of :func:`pi_gym.make_vec`, with SB3's ``vec_env_cls`` and ``vec_env_kwargs`` (as
    SB3's ``make_vec_env`` takes them, e.g. ``{"start_method": "spawn"}``) for its ``vectorization_mode``
    and ``vector_kwargs``: the settings (:class:`~pi_gym.EncodingConfig`, or its fields as keywords) are
    resolved on a probe env (:func:`~pi_gym.wrappers.proprio.probe_extraction`); every sub-environment's
    :class:`~pi_gym.ProprioObservation` gets their extraction, the :class:`PIVecEnv` around them the rest.

    Example:
        >>> venv = make_sb3_vec_env("Ant-v5", n_envs=2)
        >>> venv.observation_space["foot_vel"].shape
        (3, 40, 40)
    """
    n_envs = check_num_envs(n_envs, "n_envs")
    env_kwargs = env_kwargs or {}
    config = probe_extraction(env_id, EncodingConfig.build(config, **settings), env_kwargs)
    factory: Callable[[], gym.Env] = partial(monitored_proprio_env, env_id, env_kwargs, config.extraction)
    venv = vec_env_cls([factory] * n_envs, **(vec_env_kwargs or {}))
    with closed_on_error(venv):
        return PIVecEnv(venv, config=config)
