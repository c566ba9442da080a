"""The foot force estimated from joint torques, checked against MuJoCo's contact forces and its dynamics."""

from __future__ import annotations

import copy
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import pi_gym  # noqa: F401  (registers the envs)
from pi_gym.contact import GRFThreshold, ModelInput, contact_metrics, model_inputs, vertical_forces
from pi_gym.datasets import CollectConfig, RolloutDataset, collect
from pi_gym.envs.gaits import GaitController
from pi_gym.signals import SIGNALS, Layout
from pi_gym.sources import MujocoSource

G = 9.81


def forces(env: gym.Env, info: dict) -> tuple[np.ndarray, np.ndarray]:
    """The estimated and the simulator's foot forces ``(n_legs, 3)`` of a step, noise-free, base frame."""
    slices = env.unwrapped.layout.slices()
    clean = info["clean_proprio"]
    return clean[slices["foot_force_estimate"]].reshape(-1, 3), clean[slices["foot_force"]].reshape(-1, 3)


def weight(env: gym.Env) -> float:
    u = env.unwrapped
    return float(u.model.body_subtreemass[u.base_body]) * G


def stand(env: gym.Env, steps: int = 100) -> dict:
    """Hold the standing pose (zero position actions) for ``steps`` steps, 2 s by default; the last info."""
    env.reset(seed=0)
    for _ in range(steps):
        *_, info = env.step(np.zeros(12, np.float32))
    return info


def base_jacobians(env: gym.Env) -> np.ndarray:
    """Each leg's ``d foot_pos / d q`` of its joints ``(n_legs, 3, 3)``, base frame, by central differences.

    From the ``foot_pos`` signal alone (forward kinematics relative to the base), so neither ``mj_jac`` nor
    the rotation into the base frame: the base-frame force ``f`` then has ``J^T f`` on the leg's joints.
    """
    u = env.unwrapped
    model, work = u.model, copy.copy(u.data)
    source = MujocoSource(model, Layout(("foot_pos",), u.layout.morphology))
    legs = u.layout.morphology.legs
    jac, h = np.zeros((len(legs), 3, 3)), 1e-6
    for n, leg in enumerate(legs):
        for k, joint in enumerate(leg.joints):
            adr = model.joint(joint).qposadr[0]
            q = work.qpos[adr]
            tips = []
            for step in (h, -h):
                work.qpos[adr] = q + step
                tips.append(source.read(work, np.zeros(source.layout.size)).reshape(-1, 3)[n])
            work.qpos[adr] = q
            jac[n, :, k] = (tips[0] - tips[1]) / (2 * h)
    return jac


def leg_dofs(env: gym.Env) -> list[list[int]]:
    u = env.unwrapped
    return [[int(u.model.joint(j).dofadr[0]) for j in leg.joints] for leg in u.layout.morphology.legs]


def test_a_standing_b2_carries_its_weight_by_the_estimate_as_by_the_contacts():
    env = gym.make("pi_gym/B2-v0")
    info = stand(env)
    assert np.abs(env.unwrapped.data.qvel).max() < 0.02  # at rest
    estimate, oracle = forces(env, info)
    # measured: the estimates sum to 0.9988 m g (the contacts to 0.9989 m g, still settling), 0.07 N apart
    np.testing.assert_allclose(estimate[:, 2].sum(), weight(env), rtol=0.01)
    np.testing.assert_allclose(estimate, oracle, atol=0.5)
    assert np.all(estimate[:, 2] > 0.15 * weight(env))  # the ground pushes every foot up


def test_on_a_slope_the_base_frame_estimate_holds_the_tilted_weight():
    # a slope as tilted gravity, the robot turned 90 degrees: in its base frame the uphill force is along -x
    env = gym.make("pi_gym/B2-v0")
    u = env.unwrapped
    tilt = np.radians(12)
    u.model.opt.gravity[:] = G * np.array([0.0, np.sin(tilt), -np.cos(tilt)])  # downhill is world +y
    env.reset(seed=0)
    u.data.qpos[3:7] = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]  # yaw 90: base x is world y
    for _ in range(100):
        *_, info = env.step(np.zeros(12, np.float32))
    estimate, oracle = forces(env, info)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, u.data.qpos[3:7])
    support = rot.reshape(3, 3).T @ (-weight(env) / G * u.model.opt.gravity)  # what holds the robot still
    assert support[0] < -0.15 * weight(env)
    np.testing.assert_allclose(oracle.sum(axis=0), support, atol=0.002 * weight(env))
    # the estimate puts the force at the foot sphere's centre, the friction acts 3.2 cm below it; measured:
    # 2.9 N per foot, 11 N (0.014 m g) in all
    np.testing.assert_allclose(estimate.sum(axis=0), support, atol=0.03 * weight(env))
    np.testing.assert_allclose(estimate, oracle, atol=5.0)


@pytest.fixture(scope="module")
def trot() -> tuple[list[tuple[np.ndarray, ...]], list[list[int]], float]:
    """B2 trotting and turning under its reference gait, every 5th step of 4 s after 1 s.

    Per sampled step: the estimate, the contact forces, the contacts, the finite-difference Jacobians, the
    load ``qfrc_bias - qfrc_actuator - qfrc_passive`` and the inertial force ``M qacc``; then each leg's dofs
    and the robot's weight.
    """
    env = gym.make("pi_gym/B2-v0", command=(0.5, 0.0, 0.3), action_scale=1.0)
    u = env.unwrapped
    model, data = u.model, u.data
    env.reset(seed=0)
    controller = GaitController(u, "trot")
    inertia_matrix = np.zeros((model.nv, model.nv))
    samples = []
    for step in range(250):
        *_, terminated, _, info = env.step(controller.action())
        assert not terminated
        if step < 50 or step % 5:
            continue
        mujoco.mj_fullM(model, data, inertia_matrix)  # of the last forward pass, like the torques
        load = data.qfrc_bias - data.qfrc_actuator - data.qfrc_passive
        samples.append(
            (*forces(env, info), info["contact"], base_jacobians(env), load, inertia_matrix @ data.qacc)
        )
    assert np.degrees(np.arccos(data.xmat[u.base_body, 0])) > 30  # it has turned: base frame != world
    return samples, leg_dofs(env), weight(env)


def test_the_estimate_solves_the_legs_torque_balance_in_the_base_frame(trot):
    samples, dofs, _ = trot
    for estimate, _, _, jac, load, _ in samples:
        for n, leg in enumerate(dofs):
            np.testing.assert_allclose(jac[n].T @ estimate[n], load[leg], atol=1e-4)


def test_what_the_estimate_leaves_out_is_the_legs_inertia(trot):
    samples, dofs, _ = trot
    worst = 0.0
    for estimate, oracle, contact, jac, _, inertia in samples:
        for n, leg in enumerate(dofs):
            dynamic = estimate[n] + np.linalg.solve(jac[n].T, inertia[leg])
            if contact[n]:
                worst = max(worst, np.abs(dynamic - oracle[n]).max())
            else:  # nothing touches a swinging foot: its estimate is its leg's inertia alone
                np.testing.assert_allclose(dynamic, 0, atol=1e-6)
    # a stance foot: the friction's moment about the foot centre and one physics step between the Jacobian
    # and the forces (measured: 14.7 N, of stance forces up to 565 N)
    assert worst < 25


def test_stance_feet_estimate_the_contact_force_and_swinging_feet_read_their_inertia(trot):
    samples, _, mg = trot
    estimate, oracle, contact = (np.array([s[i] for s in samples]) for i in range(3))
    stance_error = np.abs(estimate - oracle)[contact][:, 2] / mg
    swing = np.abs(estimate[~contact][:, 2]) / mg
    # measured (of m g = 819 N): stance |error| median 0.007, 90th percentile 0.029 (0.35 at a touchdown);
    # swing |z| median 0.087, 95th percentile 0.13, while stance feet carry a median 0.40
    assert np.median(oracle[contact][:, 2]) / mg > 0.3
    assert np.median(stance_error) < 0.03 and np.percentile(stance_error, 90) < 0.08
    assert np.median(swing) < 0.15 and np.percentile(swing, 95) < 0.25


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    """A small B2 dataset of reference trots, collected with the default signals and noise."""
    out = tmp_path_factory.mktemp("force-estimate") / "b2"
    config = CollectConfig(
        "b2", gaits=("trot",), samples=400, out=str(out), episodes_per_shard=4, seconds=2.0,
        controller="reference",
    )  # fmt: skip
    collect(config, progress=False)
    return out


def test_a_collection_records_the_estimate_and_a_threshold_on_it_finds_the_contacts(data_dir):
    dataset = RolloutDataset(data_dir, 10)
    assert dataset.file_signals == tuple(SIGNALS) and "foot_force_estimate" in dataset.signals
    model = GRFThreshold(signal="foot_force_estimate")
    assert model.input_kind is ModelInput.FOOT_FORCE_ESTIMATE
    x, states = model_inputs(model.input_kind, dataset, None, None, 1)
    np.testing.assert_array_equal(x, vertical_forces(dataset, signal="foot_force_estimate")[0])
    # measured: 0.94 (a threshold of 92 N), the oracle's 1.0
    assert contact_metrics(model.fit(x, states).predict(x), states)["leg_avg_accuracy"] > 0.85
    oracle, same = model_inputs(GRFThreshold().input_kind, dataset, None, None, 1)
    np.testing.assert_array_equal(states, same)
    assert not np.array_equal(x, oracle)


def test_force_baselines_refuse_an_unknown_signal_or_a_dataset_without_theirs(data_dir):
    dataset = RolloutDataset(data_dir, 10)
    old = RolloutDataset(data_dir, 10, ("foot_force", "joint_pos"))  # as a dataset of before the estimate
    with pytest.raises(
        ValueError,
        match=r"^the estimated-force baseline needs the foot_force_estimate signal \(recorded by datasets "
        r"collected after pi-gym 0\.1\.0\); the dataset reads \['foot_force', 'joint_pos'\]$",
    ):
        vertical_forces(old, signal="foot_force_estimate")
    with pytest.raises(ValueError, match=r"^the GRF baseline needs the foot_force signal; the dataset reads"):
        vertical_forces(RolloutDataset(data_dir, 10, ("joint_pos",)))
    accepted = r"must be one of \['foot_force', 'foot_force_estimate'\], got 'joint_torque'$"
    with pytest.raises(ValueError, match=r"^signal " + accepted):
        vertical_forces(dataset, signal="joint_torque")
    with pytest.raises(ValueError, match=r"^signal " + accepted):
        GRFThreshold(signal="joint_torque")
    with pytest.raises(ValueError, match="lead must be 0, got 2"):
        model_inputs(ModelInput.FOOT_FORCE_ESTIMATE, dataset, None, None, 1, lead=2)
