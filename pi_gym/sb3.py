"""Stable-Baselines3 ``VecEnv`` wrapper: workers extract proprioception, the main process encodes PIs."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from .encoding import NanPolicy
from .registration import shared_proprio_kwargs
from .wrappers import BatchEncoder, ProprioObservation, load_contact_head

if TYPE_CHECKING:
    from .contact.head import ContactHead


class PIVecEnv(VecEnvWrapper):
    """PI observations for an SB3 ``VecEnv`` whose sub-environments are :class:`~pi_gym.ProprioObservation`.

    Every step encodes all sub-environments in one batched call. When a sub-environment's episode ends, SB3
    has already reset it: its history restarts from the new episode's first sample, and
    ``infos[i]["terminal_observation"]`` holds the PI of the episode's last window (for bootstrapping).

    Args:
        venv: e.g. ``SubprocVecEnv([lambda: ProprioObservation(gym.make("Ant-v5")), ...])``.
        window: Window length ``w >= 3``.
        include_proprio: Also return the raw samples under ``"proprio"``.
        nan_policy: See :class:`~pi_gym.PIObservation`.
        alpha: Spike-gate sensitivity.
        margin: Local-range widening.
        contact_head: Add per-foot contact probabilities (see :class:`~pi_gym.PIObservation`; the
            sub-environments must use the head's bounds, as :func:`make_sb3_vec_env` arranges).

    Example:
        >>> from stable_baselines3.common.vec_env import DummyVecEnv
        >>> venv = PIVecEnv(DummyVecEnv([lambda: ProprioObservation(gym.make("Ant-v5"))] * 2))
        >>> venv.reset()["joint_vel"].shape
        (2, 3, 40, 40)
    """

    def __init__(
        self,
        venv: VecEnv,
        window: int = 10,
        include_proprio: bool = False,
        *,
        nan_policy: NanPolicy = "raise",
        alpha: float = 1.0,
        margin: float = 0.05,
        contact_head: str | ContactHead | None = None,
    ) -> None:
        self.pi = BatchEncoder(
            venv.get_attr, "VecEnv", venv.num_envs, window, include_proprio, nan_policy, alpha, margin,
            contact_head,
        )  # fmt: skip
        self.layout, self.bounds, self.encoder = self.pi.layout, self.pi.bounds, self.pi.encoder
        super().__init__(venv, observation_space=self.pi.single_space)

    def reset(self) -> dict[str, NDArray]:
        """Reset every sub-environment; every history starts from its first sample."""
        samples = self.venv.reset()
        return self.pi.observation(self.encoder.reset(samples), samples)

    def step_wait(self) -> tuple[dict[str, NDArray], NDArray, NDArray, list[dict[str, Any]]]:
        """Collect the step of every sub-environment and encode them in one call."""
        samples, rewards, dones, infos = self.venv.step_wait()
        if not dones.any():
            return self.pi.observation(self.encoder.push(samples), samples), rewards, dones, infos
        last = np.array(samples, copy=True)
        for i in np.flatnonzero(dones):
            last[i] = infos[i]["terminal_observation"]
        final = self.pi.observation(self.encoder.push(last), last)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = {k: v[i].copy() for k, v in final.items()}
        images = self.encoder.reset(samples, mask=np.asarray(dones, dtype=bool))
        return self.pi.observation(images, samples), rewards, dones, infos


def _proprio_env(env_id: str, env_kwargs: dict[str, Any], proprio_kwargs: dict[str, Any]) -> gym.Env:
    """One sub-environment: raw proprioception, episode returns recorded by SB3's ``Monitor``."""
    return Monitor(ProprioObservation(gym.make(env_id, **env_kwargs), **proprio_kwargs))


def make_sb3_vec_env(
    env_id: str,
    n_envs: int,
    *,
    vec_env_cls: type[DummyVecEnv] | type[SubprocVecEnv] = DummyVecEnv,
    env_kwargs: dict[str, Any] | None = None,
    window: int = 10,
    include_proprio: bool = False,
    nan_policy: NanPolicy = "raise",
    contact_head: str | ContactHead | None = None,
    **proprio_kwargs: Any,
) -> PIVecEnv:
    """An SB3 ``VecEnv`` of ``env_id`` with PI observations; bounds resolved once and shared by all workers.

    Example:
        >>> venv = make_sb3_vec_env("Ant-v5", n_envs=2)
        >>> venv.observation_space["foot_vel"].shape
        (3, 40, 40)
    """
    env_kwargs = env_kwargs or {}
    head = load_contact_head(contact_head)
    shared = shared_proprio_kwargs(env_id, env_kwargs, proprio_kwargs, head)
    factory: Callable[[], gym.Env] = partial(_proprio_env, env_id, env_kwargs, shared)
    return PIVecEnv(
        vec_env_cls([factory] * n_envs), window, include_proprio, nan_policy=nan_policy, contact_head=head
    )
