"""A replay buffer for PI observations that stores every observation once.

SB3's ``DictReplayBuffer`` keeps each transition's observation and next observation, and cannot use
``optimize_memory_usage``; with PIs (21,600 bytes per observation for a quadruped) its default million
transitions need 43 GB. :class:`PIReplayBuffer` takes the next observation of a transition from the
following slot, as SB3's ``ReplayBuffer(optimize_memory_usage=True)`` does for arrays, and keeps the true
final observation of each transition that ends an episode on the side (SB3's own buffer loses it).
"""

from __future__ import annotations

import resource
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import BaseBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


def transition_bytes(observation_space: spaces.Dict, action_space: spaces.Space) -> int:
    """Bytes one transition takes in a :class:`PIReplayBuffer`.

    The observation once, the action (float32), the reward, done and timeout flags (float32 each).

    Example:
        >>> import pi_gym
        >>> env = pi_gym.make("Ant-v5")
        >>> transition_bytes(env.observation_space, env.action_space)
        21644
    """
    obs = sum(int(np.prod(s.shape)) * np.dtype(s.dtype).itemsize for s in observation_space.spaces.values())
    return obs + 4 * (int(np.prod(action_space.shape)) + 3)


def available_bytes() -> int | None:
    """Bytes this process can still allocate, ``None`` where the system does not say (no ``/proc``).

    The free memory (``MemAvailable``) and, under an address-space limit (``ulimit -v``), what is left of it.
    """
    limits = []
    meminfo, status = Path("/proc/meminfo"), Path("/proc/self/status")
    if meminfo.is_file():
        fields = dict(line.split(":", 1) for line in meminfo.read_text().splitlines() if ":" in line)
        if "MemAvailable" in fields:
            limits.append(int(fields["MemAvailable"].split()[0]) * 1024)
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY and status.is_file():
        fields = dict(line.split(":", 1) for line in status.read_text().splitlines() if ":" in line)
        limits.append(soft - int(fields["VmSize"].split()[0]) * 1024)
    return min(limits) if limits else None


class PIReplayBuffer(BaseBuffer):
    """An off-policy replay buffer for ``Dict`` observations (PIs) that stores each observation once.

    Slot ``t`` holds the observation of transition ``t``; its next observation is slot ``t + 1``, except for
    a transition that ends an episode, whose final observation (``infos["terminal_observation"]``) is kept
    apart until the slot is overwritten. A full buffer never samples its oldest slot, whose observation has
    been replaced by the newest transition's next observation. Bytes per transition:
    :func:`transition_bytes`, plus one observation per episode end held in the buffer. A size that does not
    fit in the memory (or address space) left gets a ``ValueError`` before anything is allocated.

    Args:
        buffer_size: Transitions kept (over all envs).
        observation_space: A ``Dict`` of ``Box`` entries.
        action_space: The action space.
        device: Torch device of the samples.
        n_envs: Parallel environments.
        optimize_memory_usage: Ignored: this buffer always stores observations once.
        handle_timeout_termination: Treat truncated episodes as not done (bootstrap from the final
            observation), as SB3 does.

    Example:
        >>> from stable_baselines3 import SAC
        >>> from pi_gym.sb3 import make_sb3_vec_env
        >>> venv = make_sb3_vec_env("Ant-v5", 1)
        >>> model = SAC("PIPolicy", venv, buffer_size=1000, replay_buffer_class=PIReplayBuffer)
    """

    observation_space: spaces.Dict
    obs_shape: dict[str, tuple[int, ...]]  # type: ignore[assignment]

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: torch.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            raise ValueError(f"PIReplayBuffer takes a Dict observation space, got {observation_space}")
        super().__init__(buffer_size, observation_space, action_space, device, n_envs=n_envs)
        self.buffer_size = max(buffer_size // n_envs, 1)  # slots, each holding one step of every env
        per = transition_bytes(observation_space, action_space)
        need, left = self.buffer_size * n_envs * per, available_bytes()
        if left is not None and need > left:
            raise ValueError(
                f"a replay buffer of {buffer_size:,} transitions needs {need / 1e9:.1f} GB"
                f" ({per:,} bytes per transition) but {left / 1e9:.1f} GB of memory is left: pass "
                f"buffer_size <= {int(0.8 * left / per):,}"
            )
        self.observations = {
            k: np.zeros((self.buffer_size, n_envs, *s.shape), dtype=s.dtype)
            for k, s in observation_space.spaces.items()
        }
        self.actions = np.zeros((self.buffer_size, n_envs, self.action_dim), dtype=np.float32)
        self.rewards = np.zeros((self.buffer_size, n_envs), dtype=np.float32)
        self.dones = np.zeros((self.buffer_size, n_envs), dtype=np.float32)
        self.timeouts = np.zeros((self.buffer_size, n_envs), dtype=np.float32)
        self.handle_timeout_termination = handle_timeout_termination
        self.final: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        """Final observation of every transition ``(slot, env)`` in the buffer that ends an episode."""

    def add(
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one step of every env: its observation here, its next observation in the following slot."""
        pos, following = self.pos, (self.pos + 1) % self.buffer_size
        for key, store in self.observations.items():
            store[pos] = obs[key]
            store[following] = next_obs[key]
        self.actions[pos] = np.asarray(action).reshape(self.n_envs, self.action_dim)
        self.rewards[pos], self.dones[pos] = reward, done
        if self.handle_timeout_termination:
            self.timeouts[pos] = [info.get("TimeLimit.truncated", False) for info in infos]
        for env in range(self.n_envs):
            self.final.pop((pos, env), None)
            if done[env]:
                self.final[(pos, env)] = {k: np.array(v[env]) for k, v in next_obs.items()}
        self.pos = following
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> DictReplayBufferSamples:
        """A uniform batch of stored transitions (never the oldest slot of a full buffer).

        Draws from NumPy's global generator, as SB3's buffers do, so ``set_random_seed`` seeds it.
        """
        if self.full:
            slots = (np.random.randint(1, self.buffer_size, size=batch_size) + self.pos) % self.buffer_size  # noqa: NPY002
        else:
            slots = np.random.randint(0, self.pos, size=batch_size)  # noqa: NPY002
        return self._get_samples(slots, env)

    def _get_samples(
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        envs = np.random.randint(0, self.n_envs, size=len(batch_inds))  # noqa: NPY002
        following = (batch_inds + 1) % self.buffer_size
        obs = {k: v[batch_inds, envs] for k, v in self.observations.items()}
        next_obs = {k: v[following, envs] for k, v in self.observations.items()}
        for i in np.flatnonzero(self.dones[batch_inds, envs]):
            for key, value in self.final[(int(batch_inds[i]), int(envs[i]))].items():
                next_obs[key][i] = value
        dones = self.dones[batch_inds, envs] * (1 - self.timeouts[batch_inds, envs])
        return DictReplayBufferSamples(
            observations={k: self.to_torch(v) for k, v in self._normalize_obs(obs, env).items()},
            actions=self.to_torch(self.actions[batch_inds, envs]),
            next_observations={k: self.to_torch(v) for k, v in self._normalize_obs(next_obs, env).items()},
            dones=self.to_torch(dones).reshape(-1, 1),
            rewards=self.to_torch(self._normalize_reward(self.rewards[batch_inds, envs], env)).reshape(-1, 1),
        )
