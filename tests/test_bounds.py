"""Bounds: one serialisation, one equality, and calibration on a copy of the env."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import mujoco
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


def _pendulum_ranges(length: float) -> dict[str, tuple[float, float]]:
    """A point-mass pendulum of ``length`` swung from 1 rad: ranges of its rate, tip speed, acceleration."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(
        f"""<mujoco><option timestep="0.0005" integrator="RK4"/><worldbody><body>
        <joint name="swing" type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.01" pos="0 0 -{length}" mass="1"/>
        <site name="tip" pos="0 0 -{length}"/></body></worldbody>
        <sensor><accelerometer site="tip"/></sensor></mujoco>"""
    )
    data = mujoco.MjData(model)
    data.qpos[0] = 1.0
    rate, speed, acc = [], [], []
    for _ in range(int(3 * np.sqrt(length / 9.81) * 2 * np.pi / model.opt.timestep)):  # 3 small-angle periods
        mujoco.mj_step(model, data)
        rate.append(data.qvel[0])
        speed.append(data.qvel[0] * length)
        acc.append(np.linalg.norm(data.sensordata))
    return {
        s: (min(v), max(v)) for s, v in (("base_ang_vel", rate), ("foot_vel", speed), ("base_lin_acc", acc))
    }


def test_froude_scaled_bounds_of_a_pendulum_are_those_of_a_pendulum_four_times_longer():
    short, long = _pendulum_ranges(0.25), _pendulum_ranges(1.0)
    bounds = Bounds({s: (np.full((1, 1, 3), lo), np.full((1, 1, 3), hi)) for s, (lo, hi) in short.items()})
    scaled = pi_gym.bounds.froude_scaled(bounds, 4.0)
    for s, (lo, hi) in long.items():  # rates halve, speeds double, accelerations stay
        np.testing.assert_allclose(scaled.values[s][0][0, 0, 0], lo, rtol=2e-3)
        np.testing.assert_allclose(scaled.values[s][1][0, 0, 0], hi, rtol=2e-3)
    assert scaled.meta["froude_scaled"]["length_ratio"] == 4.0
    with pytest.raises(ValueError, match="length_ratio must be a positive finite number, got 0"):
        pi_gym.bounds.froude_scaled(bounds, 0)
    with pytest.raises(ValueError, match=r"signals \['knee'\]: no unit known"):
        pi_gym.bounds.froude_scaled(Bounds({"knee": bounds.values["foot_vel"]}), 2.0)


def test_froude_scaled_model_reach_of_go1_is_that_of_b2():
    go1, b2 = pi_gym.make("pi_gym/Go1-v0"), pi_gym.make("pi_gym/B2-v0")
    lengths = [pi_gym.bounds.leg_lengths(e.unwrapped.model, e.layout) for e in (go1, b2)]
    assert lengths[0]["LF"] == pytest.approx(0.506) and lengths[1]["LF"] == pytest.approx(0.8197, abs=1e-4)
    reach = [
        Bounds({"foot_pos": pi_gym.bounds.model_bounds(e.unwrapped.model, e.layout)["foot_pos"]})
        for e in (go1, b2)
    ]
    scaled = pi_gym.bounds.froude_scaled(reach[0], lengths[1]["LF"] / lengths[0]["LF"])
    half_width = [(b.values["foot_pos"][1] - b.values["foot_pos"][0]) / 2 for b in (scaled, reach[1])]
    np.testing.assert_allclose(half_width[0], half_width[1])  # the box of a leg's reach grows with its length


def test_a_leg_chain_that_does_not_reach_its_base_is_refused_not_walked_forever():
    env = pi_gym.make("pi_gym/Go1-v0")
    model, layout = env.unwrapped.model, env.layout
    lf_foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, layout.morphology.legs[0].foot)
    lf_thigh = model.body(
        int(model.body_parentid[model.body_parentid[lf_foot]])
    ).name  # RF's foot is not below
    for base, message in (
        ("torsoo", "base 'torsoo' is not a body"),
        (lf_thigh, "leg RF's foot .* not below"),
    ):
        morphology = dataclasses.replace(layout.morphology, base=base)
        with pytest.raises(ValueError, match=message):
            pi_gym.bounds.leg_lengths(model, dataclasses.replace(layout, morphology=morphology))
