"""Stable-Baselines3 ``VecEnv`` wrapper: workers extract proprioception, the main process encodes PIs."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from .encoding import NanPolicy
from .wrappers.encoder import BatchEncoder, load_head, sub_env_layout
from .wrappers.proprio import ProprioObservation, shared_extraction

if TYPE_CHECKING:
    from .contact.head import ContactHead


class PIVecEnv(VecEnvWrapper):
    """PI observations for an SB3 ``VecEnv`` whose sub-environments are :class:`~pi_gym.ProprioObservation`.

    Every step encodes all sub-environments in one batched call. When a sub-environment's episode ends, SB3
    has already reset it: its history restarts from the new episode's first sample, and
    ``infos[i]["terminal_observation"]`` holds the PI observation of the episode's last window (for
    bootstrapping); :class:`~pi_gym.wrappers.encoder.BatchEncoder` does both, in its same-step mode.

    Args:
        venv: e.g. ``SubprocVecEnv([lambda: ProprioObservation(gym.make("Ant-v5")), ...])``.
        window, include_proprio, nan_policy, alpha, margin: As for :class:`~pi_gym.PIObservation`.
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
        *,
        window: int = 10,
        include_proprio: bool = False,
        nan_policy: NanPolicy = "raise",
        alpha: float = 1.0,
        margin: float = 0.05,
        contact_head: str | Path | ContactHead | None = None,
    ) -> None:
        self.layout, self.bounds = sub_env_layout(venv.env_method, venv.get_attr, "VecEnv")
        self.contact_head = load_head(contact_head)
        self.pi = BatchEncoder(
            venv.observation_space, self.layout, self.bounds, venv.num_envs, window=window,
            include_proprio=include_proprio, nan_policy=nan_policy, alpha=alpha, margin=margin,
            contact_head=self.contact_head, autoreset_mode=AutoresetMode.SAME_STEP,
        )  # fmt: skip
        self.encoder = self.pi.encoder
        super().__init__(venv, observation_space=self.pi.single_observation_space)

    def reset(self) -> dict[str, NDArray]:
        """Reset every sub-environment; every history starts from its first sample."""
        return self.pi.reset(self.venv.reset())

    def step_wait(self) -> tuple[dict[str, NDArray], NDArray, NDArray, list[dict[str, Any]]]:
        """Collect the step of every sub-environment and encode them in one call."""
        obs, rewards, dones, infos = self.venv.step_wait()
        pi, finals = self.pi.step(obs, dones, [info.get("terminal_observation") for info in infos])
        for i, final in finals.items():
            infos[i]["terminal_observation"] = final
        return pi, rewards, dones, infos


def monitored_proprio_env(env_id: str, env_kwargs: dict[str, Any], extraction: dict[str, Any]) -> gym.Env:
    """One SB3 sub-environment: ``ProprioObservation`` of ``env_id``, episode returns recorded by ``Monitor``.

    ``extraction`` holds the arguments of :class:`~pi_gym.ProprioObservation` shared by every sub-environment
    (see :func:`~pi_gym.wrappers.proprio.shared_extraction`), so that all of them read the same signals.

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
    vec_env_cls: type[DummyVecEnv] | type[SubprocVecEnv] = DummyVecEnv,
    env_kwargs: dict[str, Any] | None = None,
    window: int = 10,
    include_proprio: bool = False,
    nan_policy: NanPolicy = "raise",
    alpha: float = 1.0,
    margin: float = 0.05,
    contact_head: str | Path | ContactHead | None = None,
    **extraction: Any,
) -> PIVecEnv:
    """An SB3 ``VecEnv`` of ``env_id`` with PI observations; bounds resolved once and shared by all workers.

    Takes the arguments of :func:`pi_gym.make_vec`: the encoding ones here, and ``extraction``
    (``signals``, ``morphology``, ``bounds``, ``source``, ``passthrough``, ``calibration_steps``) for
    every sub-environment's :class:`~pi_gym.ProprioObservation`.

    Example:
        >>> venv = make_sb3_vec_env("Ant-v5", n_envs=2)
        >>> venv.observation_space["foot_vel"].shape
        (3, 40, 40)
    """
    env_kwargs = env_kwargs or {}
    probe = gym.make(env_id, **env_kwargs)
    head = load_head(contact_head, probe)
    probe, shared = shared_extraction(probe, head, **extraction)
    probe.close()
    factory: Callable[[], gym.Env] = partial(monitored_proprio_env, env_id, env_kwargs, shared)
    return PIVecEnv(
        vec_env_cls([factory] * n_envs), window=window, include_proprio=include_proprio,
        nan_policy=nan_policy, alpha=alpha, margin=margin, contact_head=head,
    )  # fmt: skip
