"""EncodingConfig: one config taken whole by every entry point, keywords that build one, its errors."""

from __future__ import annotations

import dataclasses
import pickle

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

import pi_gym
from pi_gym import EncodingConfig, PIObservation, PIVectorObservation, ProprioObservation
from pi_gym.sb3 import PIVecEnv, make_sb3_vec_env
from pi_gym.wrappers import BatchEncoder

SETTINGS = {
    "window": 5,
    "signals": ("joint_pos", "joint_vel", "base_ang_vel"),
    "include_proprio": True,
    "bounds": {"joint_vel": (-8.0, 8.0)},
    "nan_policy": "hold",
    "alpha": 2.0,
    "margin": 0.1,
}
CONFIG = EncodingConfig(**SETTINGS)
ACTIONS = np.random.default_rng(0).uniform(-1, 1, (4, 2, 8)).astype(np.float32)


def extracting_vec_env() -> DummyVecEnv:
    """An SB3 VecEnv of two Ant-v5 that extract with the extraction settings of CONFIG."""
    return DummyVecEnv([lambda: ProprioObservation(gym.make("Ant-v5"), config=CONFIG)] * 2)


ENTRY_POINTS = {
    "PIObservation": lambda **kw: PIObservation(gym.make("Ant-v5"), **kw),
    "make": lambda **kw: pi_gym.make("Ant-v5", **kw),
    "PIVectorObservation": lambda **kw: PIVectorObservation(gym.make_vec("Ant-v5", 2), **kw),
    "make_vec": lambda **kw: pi_gym.make_vec("Ant-v5", 2, **kw),
    "make_sb3_vec_env": lambda **kw: make_sb3_vec_env("Ant-v5", 2, **kw),
    "PIVecEnv": lambda **kw: PIVecEnv(extracting_vec_env(), **kw),
}


def rollout(env) -> list[dict]:
    """Observations of a reset and four steps, for a single env, a Gymnasium vector env or an SB3 VecEnv."""
    if isinstance(env, VecEnv):
        env.seed(0)
        return [env.reset(), *(env.step(a)[0] for a in ACTIONS)]
    single = isinstance(env, gym.Env)
    return [env.reset(seed=0)[0], *(env.step(a[0] if single else a)[0] for a in ACTIONS)]


@pytest.mark.parametrize("entry_point", ENTRY_POINTS)
def test_a_config_taken_whole_gives_what_its_keywords_give(entry_point):
    whole, keywords = ENTRY_POINTS[entry_point](config=CONFIG), ENTRY_POINTS[entry_point](**SETTINGS)
    assert whole.config == keywords.config
    # resolved: the morphology, bounds and pass-through entries found on the env
    assert whole.config == CONFIG.replace(
        morphology=whole.layout.morphology, bounds=whole.bounds, passthrough=()
    )
    first = rollout(whole)
    assert sorted(first[0]) == ["base_ang_vel", "joint_pos", "joint_vel", "proprio"]
    assert first[0]["joint_pos"].shape[-2:] == (20, 20)  # window 5
    for a, b in zip(first, rollout(keywords), strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    whole.close()
    keywords.close()


def test_batch_encoder_takes_a_config_whole():
    env = ProprioObservation(gym.make("Ant-v5"), config=CONFIG)
    whole = BatchEncoder(env.observation_space, env.layout, env.bounds, 1, config=CONFIG)
    keywords = BatchEncoder(env.observation_space, env.layout, env.bounds, 1, **SETTINGS)
    assert (
        whole.config == keywords.config == CONFIG.replace(morphology=env.layout.morphology, bounds=env.bounds)
    )
    sample = env.reset(seed=0)[0][None]
    for a, b in ((whole.reset(sample), keywords.reset(sample)), (whole.step(sample, [False])[0],
                 keywords.step(sample, [False])[0])):  # fmt: skip
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_a_wrappers_config_rebuilds_its_observations():
    venv = pi_gym.make_vec("Ant-v5", 2, config=CONFIG)
    alone = PIObservation(gym.make("Ant-v5"), config=venv.config)  # nothing left to resolve
    assert alone.config == venv.config and alone.bounds == venv.bounds
    obs, _ = venv.reset(seed=[3, 4])
    first, _ = alone.reset(seed=3)
    for key in obs:
        np.testing.assert_array_equal(obs[key][0], first[key], err_msg=key)


@pytest.mark.parametrize("entry_point", ENTRY_POINTS)
def test_a_config_and_a_keyword_is_a_one_line_error(entry_point):
    with pytest.raises(ValueError, match=r"got config= and the settings \['window'\] as keywords") as err:
        ENTRY_POINTS[entry_point](config=CONFIG, window=6)
    assert "config.replace(window=...)" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("field", "value", "accepted"),
    [
        ("window", 2, "an integer >= 3"),
        ("window", 5.0, "an integer >= 3"),
        ("signals", "joint_pos", "a sequence of signal names"),
        ("include_proprio", "yes", "True or False"),
        ("morphology", "trunk", "None or a pi_gym.Morphology"),
        ("bounds", {"joint_vel": 5.0}, r"a mapping \{signal: \(lo, hi\)\}"),
        ("source", {"joint_pos": "q"}, r"\{signal: \(key, indices\)\}"),
        ("passthrough", [1], "a sequence of observation keys"),
        ("nan_policy", "zero", "'raise' or 'hold'"),
        ("alpha", 0.0, "a finite number > 0"),
        ("alpha", float("nan"), "a finite number > 0"),
        ("margin", -0.1, "a finite number >= 0"),
        ("calibration_steps", 1, "an integer >= 2"),
        ("contact_head", 3, "a head's name, its directory or a pi_gym.contact.ContactHead"),
    ],
)
def test_a_bad_value_is_a_one_line_error_naming_it_and_what_is_accepted(field, value, accepted):
    with pytest.raises(ValueError, match=rf"^{field} must be .*{accepted}.*, got ") as err:
        EncodingConfig(**{field: value})
    assert repr(value) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        CONFIG.replace(**{field: value})  # a copy is checked too


def test_unknown_signals_keywords_and_types_are_named():
    with pytest.raises(ValueError, match=r"signal names from \[.*'joint_torque'.*got \['joint_acc'\]"):
        EncodingConfig(signals=("joint_acc",))
    with pytest.raises(TypeError, match=r"unknown settings \['windw'\]; the settings are \['window', "):
        pi_gym.make("Ant-v5", windw=5)
    with pytest.raises(TypeError, match=r"config must be a pi_gym\.EncodingConfig, got dict"):
        PIObservation(gym.make("Ant-v5"), config={"window": 5})
    with pytest.raises(TypeError, match=r"ProprioObservation takes the settings \[.*\], not \['window'\]"):
        ProprioObservation(gym.make("Ant-v5"), window=5)


def test_values_are_normalized_so_configs_compare_by_value():
    a = EncodingConfig(
        signals=["joint_pos"], passthrough="command", bounds={"joint_pos": (np.full(3, -1), 1)},
        source={"joint_pos": ("q", np.arange(12).reshape(2, 2, 3))},
    )  # fmt: skip
    b = EncodingConfig(
        signals=("joint_pos",), passthrough=("command",), bounds={"joint_pos": ((-1.0, -1.0, -1.0), 1.0)},
        source={"joint_pos": ("q", [[[0, 1, 2], [3, 4, 5]], [[6, 7, 8], [9, 10, 11]]])},
    )  # fmt: skip
    assert a == b and pickle.loads(pickle.dumps(a)) == a
    assert a.signals == ("joint_pos",) and a.passthrough == ("command",)
    numpy = EncodingConfig(window=np.int64(5), include_proprio=np.True_, alpha=np.float32(2), margin=0)
    assert numpy == EncodingConfig(window=5, include_proprio=True, alpha=2.0, margin=0.0)
    assert type(numpy.window) is int and type(numpy.margin) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.window = 5  # type: ignore[misc]
    for config in (a, EncodingConfig()):  # unhashable whatever it holds, not only with mappings
        with pytest.raises(TypeError, match="unhashable"):
            hash(config)


def test_the_old_keywords_still_work():
    env = pi_gym.make(
        "Ant-v5", window=6, signals=("joint_pos",), include_proprio=True, bounds={"joint_pos": (-1, 1)},
        passthrough=(), nan_policy="hold", alpha=1.5, margin=0.1, calibration_steps=100,
        env_kwargs={"max_episode_steps": 3},
    )  # fmt: skip
    assert env.config.window == 6 and env.observation_space["joint_pos"].shape == (3, 24, 24)
    assert env.bounds.sources["joint_pos"] == "user"
    vec = pi_gym.make_vec("Ant-v5", 2, window=4, vectorization_mode="sync", include_proprio=True)
    assert vec.observation_space["joint_pos"].shape == (2, 3, 16, 16)
    assert isinstance(env.encoder, BatchEncoder) and env.encoder.pi_encoder.window == 6
