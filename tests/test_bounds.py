"""Bounds: one serialisation, one equality, and calibration on a copy of the env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pi_gym
from pi_gym import Bounds, ProprioObservation


def test_to_dict_from_dict_round_trip_is_equal_and_keeps_sources_and_meta():
    bounds = pi_gym.ProprioObservation(gym.make("Ant-v5")).bounds
    again = Bounds.from_dict(bounds.to_dict())
    assert again == bounds
    assert again.sources == bounds.sources and again.meta == bounds.meta


def test_equality_is_exact_and_ignores_provenance():
    lo, hi = -np.ones((1, 1, 3)), np.ones((1, 1, 3))
    a = Bounds({"base_ang_vel": (lo, hi)}, {"base_ang_vel": "user"}, {"robot": "x"})
    assert a == Bounds({"base_ang_vel": (lo.copy(), hi.copy())}, {"base_ang_vel": "calibrated"})
    assert a != Bounds({"base_ang_vel": (lo, np.nextafter(hi, 2.0))})  # one bit off can move a pixel
    assert a != Bounds({"base_lin_acc": (lo, hi)})
    assert a != Bounds({"base_ang_vel": (lo, hi), "base_lin_acc": (lo, hi)})
    assert a.__eq__("bounds") is NotImplemented


def test_bad_dictionary_is_refused():
    with pytest.raises(ValueError, match="'signals' entry, got list"):
        Bounds.from_dict([])
    with pytest.raises(ValueError, match="need 'lo' and 'hi'"):
        Bounds.from_dict({"signals": {"joint_pos": {"lo": [0.0]}}})


def test_unknown_robot_is_calibrated_on_a_copy():
    env = gym.make("Ant-v5", xml_file=gym.make("Ant-v5").unwrapped.fullpath)  # no preset for a custom model
    env.unwrapped.spec.id = "Custom-v0"
    wrapped = ProprioObservation(env, calibration_steps=300)
    assert wrapped.bounds.sources["joint_vel"] == "calibrated"
    assert wrapped.bounds.sources["joint_pos"] == "model"
    assert env.unwrapped.data.time == 0.0  # the env itself was not stepped


def test_calibrate_percentiles():
    bounds = pi_gym.calibrate(gym.make("Ant-v5"), steps=400, signals=("joint_vel",))
    lo, hi = bounds.values["joint_vel"]
    assert lo.shape == (2, 2, 3) and np.all(hi > lo)
    assert bounds.meta["steps"] == 400
