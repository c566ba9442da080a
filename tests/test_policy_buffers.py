"""The PI replay buffer: observations stored once, true next observations, a size that fits, SAC on it."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import DictReplayBuffer

from pi_gym.policies import PIPolicy, PIReplayBuffer, transition_bytes
from pi_gym.sb3 import make_sb3_vec_env


def test_next_observations_are_the_following_ones_or_the_episode_final_one():
    venv = make_sb3_vec_env("Ant-v5", 2, env_kwargs={"max_episode_steps": 4})
    venv.seed(0)
    space, actions = venv.observation_space, venv.action_space
    ours = PIReplayBuffer(10, space, actions, n_envs=2)  # 5 slots of 2 envs: wraps after 5 steps
    sb3 = DictReplayBuffer(10, space, actions, n_envs=2)
    obs = venv.reset()
    for _ in range(12):  # three episode ends (time limits) per env; the buffer wraps twice
        action = np.stack([actions.sample() for _ in range(2)])
        new_obs, rewards, dones, infos = venv.step(action)
        next_obs = {k: v.copy() for k, v in new_obs.items()}
        for i in np.flatnonzero(dones):
            for k in next_obs:
                next_obs[k][i] = infos[i]["terminal_observation"][k]
        ours.add(obs, next_obs, action, rewards, dones, infos)
        sb3.add(obs, next_obs, action, rewards, dones, infos)
        obs = new_obs
    assert ours.full and len(ours.final) > 0
    # every slot but the oldest, both envs: the same transition as SB3's two-copy buffer
    slots = np.array([s for s in range(5) if s != ours.pos] * 2)
    np.random.seed(0)  # noqa: NPY002 (SB3's buffers draw the env of each sample from the global generator)
    a = ours._get_samples(slots)
    np.random.seed(0)  # noqa: NPY002
    b = sb3._get_samples(slots)
    for key in space.spaces:
        assert np.array_equal(a.observations[key].numpy(), b.observations[key].numpy())
        assert np.array_equal(a.next_observations[key].numpy(), b.next_observations[key].numpy())
    assert np.array_equal(a.dones.numpy(), b.dones.numpy()) and np.array_equal(a.rewards, b.rewards)
    assert sum(v.nbytes for v in ours.observations.values()) * 2 == sum(
        v.nbytes for v in sb3.observations.values()
    ) + sum(v.nbytes for v in sb3.next_observations.values())

    # random batches hold only real transitions: never the oldest slot, whose observation was overwritten
    def transitions(obs, next_obs):
        rows = [
            np.concatenate([np.asarray(v).reshape(len(v), -1) for v in d.values()], 1)
            for d in (obs, next_obs)
        ]
        return {(x.tobytes(), y.tobytes()) for x, y in zip(*rows, strict=True)}

    stored = np.repeat(slots[:4], 2), np.tile([0, 1], 4)
    real = transitions(
        *({k: v[stored] for k, v in d.items()} for d in (sb3.observations, sb3.next_observations))
    )
    batch = ours.sample(300)
    assert transitions(batch.observations, batch.next_observations) == real
    venv.close()


def test_bytes_per_transition_and_a_size_that_does_not_fit():
    venv = make_sb3_vec_env("Ant-v5", 1)
    space = venv.observation_space
    per = transition_bytes(space, venv.action_space)
    assert per == 4 * 1200 * 4 + 2 * 1200 + 4 * (8 + 3)  # four leg grids, two trunk PIs, action + 3 scalars
    with pytest.raises(ValueError, match=r"10,000,000,000 transitions needs .* GB \(21,644 bytes per"):
        PIReplayBuffer(10**10, space, venv.action_space)
    venv.close()


def test_sac_refuses_the_actor_critic_policy_by_name():
    venv = make_sb3_vec_env("Ant-v5", 1)
    with pytest.raises(AttributeError, match=r"SAC needs PISACPolicy: SAC\(PISACPolicy, env\)"):
        SAC(PIPolicy, venv, buffer_size=100, replay_buffer_class=PIReplayBuffer)
    ppo = PIPolicy(venv.observation_space, venv.action_space, lambda _: 3e-4)
    assert not hasattr(ppo, "actor") and ppo.features_extractor is not None  # other attributes as before
    venv.close()


def test_sac_on_pis_with_its_defaults_fits_in_16_gb_of_address_space(tmp_path):
    code = (
        "import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (16 << 30, 16 << 30)); "
        "from pi_gym.cli import main; main(sys.argv[1:])"
    )
    args = [
        "train", "--env", "Ant-v5", "--algo", "sac", "--obs", "pi", "--timesteps", "40", "--n-envs", "1",
        "--out", str(tmp_path), "--eval-freq", "1000", "--eval-episodes", "1", "--no-progress",
        "--env-kwargs", '{"max_episode_steps": 20}',
        "--algo-kwargs", '{"learning_starts": 20, "batch_size": 8}',
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    result = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "40 steps" in result.stdout
