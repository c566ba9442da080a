"""The convex-MPC controller on the real robot models: the force QP's physics, walking, its safety nets."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from pi_gym.envs import (
    ROBOTS,
    GaitController,
    LocomotionEnv,
    MPCController,
    controller_env_kwargs,
    make_controller,
)
from pi_gym.envs.mpc import SOLVERS, CentroidalMPC, FrictionEstimate, rigid_body
from pi_gym.envs.mpc.controller import ROBOT_DEFAULTS
from pi_gym.envs.mpc.swing import SwingTrajectory
from pi_gym.envs.terrain import CELLS, MAX_HEIGHT, height_at
from pi_gym.registration import LOCOMOTION_IDS


def _standing_problem(robot: str, **kwargs) -> tuple[CentroidalMPC, np.ndarray, np.ndarray, float]:
    """The MPC of a robot standing at rest on four feet: state, lever arms and its weight."""
    env = LocomotionEnv(robot)
    mass, inertia = rigid_body(env.model, env.standing_qpos, env.base_body)
    mpc = CentroidalMPC(
        mass, inertia, horizon=10, dt=0.04, mu=0.5, force_range=(5.0, 2 * mass * 9.81), **kwargs
    )
    controller = GaitController(env)
    com = np.r_[controller.nominal[:, :2].mean(axis=0), env.standing_height]
    feet = np.c_[controller.nominal[:, :2], np.zeros(4)] - com  # soles on the ground, relative to the COM
    x0 = np.r_[0, 0, 0, com, np.zeros(6), 9.81]
    return mpc, x0, np.tile(feet, (10, 1, 1)), mass * 9.81


@pytest.mark.parametrize("robot", ["b2", "go1"])
def test_a_standing_robots_forces_carry_its_weight(robot):
    mpc, x0, feet, weight = _standing_problem(robot)
    forces, solved = mpc.solve(x0, np.tile(x0, (10, 1)), feet, np.ones((10, 4), bool))
    assert solved
    np.testing.assert_allclose(forces.sum(axis=0), [0, 0, weight], atol=0.01 * weight)
    moment = np.cross(feet[0], forces).sum(axis=0)
    np.testing.assert_allclose(moment, 0, atol=0.01 * weight * 0.1)  # no net moment about the COM


def test_the_qp_forces_keep_to_the_friction_pyramid_and_force_bounds():
    mpc, x0, feet, _ = _standing_problem("b2")
    rng = np.random.default_rng(0)
    low, high = mpc.force_range
    for _ in range(20):  # pushed hard: large velocity and attitude errors, a trot's contact pattern
        x = x0.copy()
        x[[0, 1, 2]] = rng.uniform(-0.3, 0.3, 3)
        x[6:12] = rng.uniform(-1.5, 1.5, 6)
        contact = np.repeat([[1, 0, 0, 1], [0, 1, 1, 0]], 5, axis=0).astype(bool)
        _, solved = mpc.solve(x, np.tile(x0, (10, 1)), feet, contact)
        assert solved
        plan = mpc.plan
        fx, fy, fz = plan[contact].T
        assert np.all(np.abs(fx) <= mpc.mu * fz + 1e-6) and np.all(np.abs(fy) <= mpc.mu * fz + 1e-6)
        assert np.all(fz >= low - 1e-6) and np.all(fz <= high + 1e-6)
        assert np.all(plan[~contact] == 0)  # swing legs push nothing
        assert np.max(np.abs(fx)) > 0.3 * mpc.mu * np.min(fz)  # the pushes do use friction


def test_the_controller_assumes_its_own_friction_not_the_grounds():
    env = LocomotionEnv("b2", friction=0.2, **MPCController.env_kwargs)
    env.reset(seed=0)
    controller = MPCController(env, mu=0.4, adapt_friction=False)
    controller.action()
    assert controller.mpc.mu == 0.4


@pytest.mark.parametrize("friction", [1.0, 0.3])
def test_the_friction_estimate_holds_on_grippy_ground_and_measures_slippery_ground(friction):
    env = LocomotionEnv("b2", friction=friction, command=(0.6, -0.2, 0.2), **MPCController.env_kwargs)
    env.reset(seed=0)
    controller = MPCController(env, "trot", mu=0.5)
    estimates = []
    for _ in range(round(2.0 / env.dt)):
        env.step(controller.action())
        estimates.append(controller.mpc.mu)
    if friction > controller.mu:  # touchdowns move the soles, but no foot slides: the plan keeps mu
        assert min(estimates) > 0.9 * controller.mu
    else:  # a sliding foot pushes at the ground's friction: the plan takes half its force ratio
        np.testing.assert_allclose(min(estimates), controller.friction.margin * friction, rtol=0.1)


@pytest.mark.parametrize(
    ("robot", "gait", "seconds"),
    [("b2", "trot", 20.0)]
    + [(r, "trot", 4.0) for r in ROBOTS if r != "b2"]
    + [(r, "crawl", 4.0) for r in ROBOTS],
)
def test_each_robot_walks_a_demanding_command_without_falling_or_slipping(robot, gait, seconds):
    command = (0.6, -0.2, 0.2)
    env_id = next(i for i, r in LOCOMOTION_IDS.items() if r == robot)
    env = gym.make(env_id, command=command, **MPCController.env_kwargs).unwrapped
    env.reset(seed=0)
    controller = MPCController(env, gait)
    contacts = slips = 0
    velocities = []
    for step in range(round(seconds / env.dt)):
        action = controller.action()
        assert np.all(np.isfinite(action)) and np.all(np.abs(action[4]) <= env.torque_limits)
        _, _, terminated, _, info = env.step(action)
        assert not terminated, f"fell after {step * env.dt:.2f} s"
        assert np.all(np.abs(env.data.actuator_force) <= env.torque_limits + 1e-9)
        contacts += info["contact"].sum()
        slips += (info["contact"] & (info["foot_speed"] > 0.1)).sum()
        if step * env.dt > 1.5:
            rot = env.data.xmat[env.base_body].reshape(3, 3)
            velocities.append(np.r_[(rot.T @ env.data.qvel[:3])[:2], env.data.qvel[5]])
    assert slips / contacts < 0.1
    np.testing.assert_allclose(np.mean(velocities, axis=0), command, atol=0.1)
    assert controller.info() == {"mpc_solves": len(controller.mpc.solve_times), "mpc_failures": 0}


def _slip(robot: str, gait: str, seconds: float, **settings) -> float:
    """The stance slip fraction of a walk at a demanding command (the benchmark's measure)."""
    env = LocomotionEnv(robot, command=(0.6, -0.2, 0.2), **MPCController.env_kwargs)
    env.reset(seed=0)
    controller = MPCController(env, gait, **settings)
    contacts = slips = 0
    for _ in range(round(seconds / env.dt)):
        _, _, terminated, _, info = env.step(controller.action())
        assert not terminated
        contacts += info["contact"].sum()
        slips += (info["contact"] & (info["foot_speed"] > 0.1)).sum()
    return slips / contacts


@pytest.mark.parametrize("robot", ["go1", "go2"])
def test_the_small_robots_own_defaults_take_their_crawls_slip_down(robot):
    env = LocomotionEnv(robot, **MPCController.env_kwargs)
    controller = MPCController(env, "crawl")
    own = ROBOT_DEFAULTS[robot]
    assert {k: controller.settings[k] for k in own} == own
    np.testing.assert_allclose(controller.kp, own["swing_gain"] * env.robot.kp)
    np.testing.assert_allclose(controller.contact_kd, own.get("contact_damping", 0.0) * env.robot.kd)
    general = {"mu": 0.5, "swing_gain": 1.0, "contact_damping": 0.0, "step_height": 0.15 * controller.length}
    assert _slip(robot, "crawl", 6.0) < _slip(robot, "crawl", 6.0, **general)


def test_mini_cheetah_swings_above_the_highest_stair_step_and_damps_its_touching_feet():
    env = LocomotionEnv("mini_cheetah", **MPCController.env_kwargs)
    controller = MPCController(env, "crawl")
    assert controller.settings["step_height"] == 0.08 > 0.07  # the stairs' highest step
    np.testing.assert_allclose(controller.contact_kd, 1.0 * env.robot.kd)
    assert controller.settings["mu"] == 0.5 and controller.settings["swing_gain"] == 1.0


def test_b2_keeps_the_general_defaults_and_arguments_override_a_robots_own():
    b2 = MPCController(LocomotionEnv("b2", **MPCController.env_kwargs))
    assert (b2.settings["mu"], b2.settings["swing_gain"], b2.settings["contact_damping"]) == (0.5, 1.0, 0.0)
    assert b2.mpc.mu == 0.5
    go1 = MPCController(LocomotionEnv("go1", **MPCController.env_kwargs), mu=0.4, swing_gain=1.0)
    assert (go1.settings["mu"], go1.settings["swing_gain"], go1.mpc.mu) == (0.4, 1.0, 0.4)


@pytest.mark.parametrize(("gait", "command"), [("trot", (0.6, 0.0, 0.0)), ("crawl", (-0.6, 0.2, 0.0))])
def test_b2_climbs_blind_stairs_on_the_plane_its_feet_find(gait, command):
    env = LocomotionEnv("b2", terrain="stairs", command=command, **MPCController.env_kwargs)
    env.reset(seed=0)
    heights = env.model.hfield_data.reshape(CELLS, CELLS) * MAX_HEIGHT
    controller = MPCController(env, gait)
    heading = 0.0 if command[0] > 0 else np.pi  # towards the rising steps
    climb = []  # on the way up: the true ground under the base, the plane's height there, its attitude
    for step in range(round(8.0 / env.dt)):
        _, _, terminated, _, _ = env.step(controller.action())
        assert not terminated, f"fell after {step * env.dt:.2f} s"
        base = env.data.qpos[:2].copy()
        ground = height_at(heights, *base)
        if 0.1 < ground < 0.5:
            climb.append((ground, controller.ground.height(base), *controller.ground.attitude(heading)))
    assert height_at(heights, *env.data.qpos[:2]) > 0.5  # up the stairs to the plateau
    ground, plane, roll, pitch = np.array(climb).T
    step_height, slope = heights[heights > 1e-6].min(), heights[heights > 1e-6].min() / 0.3
    assert np.all(np.abs(plane - ground) < step_height)
    np.testing.assert_allclose(np.mean(pitch), -np.arctan(slope), atol=0.05)  # nose up the stairs' slope
    assert np.max(np.abs(roll)) < 0.1


def test_a_swing_foot_that_touches_down_early_stands():
    env = LocomotionEnv("b2", **MPCController.env_kwargs)
    env.reset(seed=0)
    ones = np.ones(env.model.nu)
    stand = np.stack([env.standing_q, 0 * ones, env.robot.kp * ones, env.robot.kd * ones, 0 * ones])
    for _ in range(25):  # 0.5 s of holding the standing pose
        env.step(stand)
    assert env.source.contacts(env.data)[1].all()  # every foot on the ground
    for sensing in (True, False):
        controller = MPCController(env, "trot", touchdown_sensing=sensing)
        controller.action()
        swing = np.flatnonzero(~controller.clock.contact())
        for progress, stands in ((0.2, False), (0.7, sensing)):  # touching at lift-off is not landing
            controller.clock.phase = (controller.clock.phase + 0.5 * progress) % 1.0
            command = controller.action()
            assert np.all((command[2].reshape(4, 3)[swing] == 0) == stands)  # stance: no position gains
            controller.clock.phase = (controller.clock.phase - 0.5 * progress) % 1.0


def test_the_body_stays_level_while_crawling_sideways():
    env = LocomotionEnv("b2", command=(0.0, 0.2, 0.0), **MPCController.env_kwargs)
    env.reset(seed=0)
    controller = MPCController(env, "crawl")
    rolls = []
    for step in range(round(4.0 / env.dt)):
        env.step(controller.action())
        rot = env.data.xmat[env.base_body].reshape(3, 3)
        if step * env.dt > 2.0:
            rolls.append(np.arctan2(rot[2, 1], rot[2, 2]))
    assert abs(np.mean(rolls)) < 0.05  # the legs' unmodelled mass rolled it 0.36 rad without integral action


def test_a_failed_solve_falls_back_to_the_static_forces_and_is_counted():
    env = LocomotionEnv("go2", command=(0.3, 0.0, 0.0), **MPCController.env_kwargs)
    env.reset(seed=0)
    controller = MPCController(env, iteration_limit=1)  # the active-set solver cannot finish in one
    for _ in range(25):
        action = controller.action()
        assert np.all(np.isfinite(action)) and np.all(np.abs(action[4]) <= env.torque_limits)
        env.step(action)
    info = controller.info()
    assert info["mpc_failures"] == info["mpc_solves"] > 0
    stance = controller.clock.contact()
    np.testing.assert_allclose(controller.forces.sum(axis=0)[2], controller.mpc.mass * 9.81)
    assert np.all(controller.forces[~stance] == 0)


def test_an_unsolvable_state_falls_back_instead_of_returning_nan():
    mpc, x0, feet, weight = _standing_problem("go1")
    x0[6] = np.nan  # a diverged state estimate
    forces, solved = mpc.solve(x0, np.tile(x0, (10, 1)), feet, np.ones((10, 4), bool))
    assert not solved and mpc.failures == 1
    np.testing.assert_allclose(forces, mpc.fallback(np.ones(4, bool)))
    assert np.isclose(forces[:, 2].sum(), weight)


@pytest.mark.parametrize("solver", list(SOLVERS))
def test_every_qp_back_end_finds_the_same_forces(solver):
    reference, x0, feet, _ = _standing_problem("b2")
    mpc = _standing_problem("b2", solver=solver)[0]
    x = x0.copy()
    x[9:12] = [0.5, -0.3, 0.2]
    contact = np.repeat([[1, 0, 0, 1], [0, 1, 1, 0]], 5, axis=0).astype(bool)
    expected, _ = reference.solve(x, np.tile(x0, (10, 1)), feet, contact)
    forces, solved = mpc.solve(x, np.tile(x0, (10, 1)), feet, contact)
    assert solved
    np.testing.assert_allclose(forces, expected, atol=0.03 * np.abs(expected).max())  # to their tolerances


@pytest.mark.parametrize("solver", list(SOLVERS))
def test_every_qp_back_end_solves_from_the_shifted_plan_when_the_feet_change(solver):
    mpc, x0, feet, _ = _standing_problem("b2", solver=solver)
    x = x0.copy()
    x[9:12] = [0.5, -0.3, 0.2]
    trot = np.repeat([[1, 0, 0, 1], [0, 1, 1, 0]], 5, axis=0).astype(bool)
    for contact in (trot, np.roll(trot, -1, axis=0), trot[::-1], np.roll(trot, -1, axis=0), trot):
        mpc.solve(x, np.tile(x0, (10, 1)), feet, contact)  # each warm-started from the last plan, shifted
    assert mpc.failures == 0  # the start gives a landing leg no force, under its lower bound


def test_swing_trajectories_start_and_end_at_rest():
    swing = SwingTrajectory(height=0.1)
    start, end = np.zeros(3), np.array([0.3, 0.1, 0.05])
    for s, point in ((0.0, start), (1.0, end)):
        p, v, _ = swing.at(start, end, s, 0.3)
        np.testing.assert_allclose(p, point, atol=1e-12)
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
    top = max(swing.at(start, end, s, 0.3)[0][2] for s in np.linspace(0, 1, 101))
    np.testing.assert_allclose(top, 0.15, atol=1e-3)  # the apex clears the higher end by the height
    p0, v0, _ = swing.at(start, end, 0.4, 0.3)  # velocities are the derivatives of the positions
    p1, _, _ = swing.at(start, end, 0.4 + 1e-6, 0.3)
    np.testing.assert_allclose((p1 - p0) / (1e-6 * 0.3), v0, rtol=1e-4)


def test_the_controllers_registry_and_bad_input():
    env = LocomotionEnv("go1", **controller_env_kwargs("reference"))
    reference = make_controller("reference", env, "crawl")
    assert isinstance(reference, GaitController) and reference.settings["gait"] == "crawl"
    assert json.loads(json.dumps(MPCController(LocomotionEnv("go1", **MPCController.env_kwargs)).settings))
    with pytest.raises(ValueError, match=r"MPCController drives a LocomotionEnv made with .*'motor'"):
        MPCController(env)
    with pytest.raises(ValueError, match=r"unknown controller 'pid'.*'mpc'"):
        make_controller("pid", env)
    motor = LocomotionEnv("go1", **controller_env_kwargs("mpc"))
    with pytest.raises(ValueError, match=r"unknown gait 'gallop'"):
        MPCController(motor, "gallop")
    with pytest.raises(ValueError, match=r"unknown QP solver 'cplex'.*'daqp'"):
        MPCController(motor, solver="cplex")
    with pytest.raises(ValueError, match="mu must be > 0"):
        MPCController(motor, mu=0.0)
    with pytest.raises(ValueError, match=r"needs 0 < floor <= nominal, got floor=0.6, nominal=0.5"):
        FrictionEstimate(0.5, floor=0.6)
