"""The locomotion environments, terrains and reference gaits, on the real robot models."""

from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pi_gym
from pi_gym.envs import ROBOTS, LocomotionEnv
from pi_gym.envs import terrain as terrains
from pi_gym.envs.gaits import GaitController
from pi_gym.registration import LOCOMOTION_IDS

LOCOMOTION_ID = {robot: env_id for env_id, robot in LOCOMOTION_IDS.items()}


def test_registered_env_passes_the_checker_and_wraps_unchanged():
    env = gym.make("pi_gym/Go1-v0")
    check_env(env.unwrapped, skip_render_check=True)
    wrapped = pi_gym.PIObservation(gym.make("pi_gym/B2-v0", noise={"joint_vel": 0.5}), include_proprio=True)
    obs, _ = wrapped.reset(seed=0)
    assert obs["joint_pos"].shape == (3, 40, 40)
    assert wrapped.observation_space.contains(obs)


def test_pi_wrapper_reads_the_noisy_signals():
    env = pi_gym.PIObservation(LocomotionEnv("go1", noise={"joint_pos": 0.05}), include_proprio=True)
    obs, _ = env.reset(seed=0)
    inner = env.unwrapped
    clean = inner.source.read(inner.data, np.zeros(inner.layout.size))
    sl = env.layout.slices()["joint_pos"]
    assert 0.02 < np.std(obs["proprio"][sl] - clean[sl]) < 0.1  # the wrapper sees what the sensors report


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_each_robot_stands_on_its_feet(robot):
    env = LocomotionEnv(robot)
    env.reset(seed=0)
    for _ in range(50):
        _, _, terminated, _, info = env.step(np.zeros(12, np.float32))
        assert not terminated
    assert info["contact"].all()
    weight = env.model.body_subtreemass[env.base_body] * 9.81
    rot = env.data.xmat[env.base_body].reshape(3, 3)
    total = (info["contact_force"] @ rot.T).sum(axis=0)
    np.testing.assert_allclose(total[2], weight, rtol=0.15)  # the feet carry the robot (it still settles)


def test_noise_is_off_by_default_and_clean_values_stay_available():
    quiet, noisy = LocomotionEnv("go1"), LocomotionEnv("go1", noise={"base_ang_vel": 0.1})
    a, info_a = quiet.reset(seed=3)
    b, info_b = noisy.reset(seed=3)
    np.testing.assert_array_equal(a["proprio"], info_a["clean_proprio"])
    np.testing.assert_array_equal(info_a["clean_proprio"], info_b["clean_proprio"])
    sl = noisy.layout.slices()["base_ang_vel"]
    assert not np.allclose(b["proprio"][sl], info_b["clean_proprio"][sl])
    others = np.ones(noisy.layout.size, bool)
    others[sl] = False
    np.testing.assert_array_equal(b["proprio"][others], info_b["clean_proprio"][others])


@pytest.mark.parametrize("name", terrains.TERRAINS)
def test_terrains(name):
    heights = terrains.generate(name, np.random.default_rng(0))
    assert heights.shape == (terrains.CELLS, terrains.CELLS)
    assert heights.min() >= 0 and heights.max() <= terrains.MAX_HEIGHT
    assert terrains.height_at(heights, 0.0, 0.0) == 0.0  # a flat start
    if name != "flat":
        assert heights.max() > 0.02
    env = LocomotionEnv("go1", terrain=name)
    env.reset(seed=0)
    top = env.model.hfield_data.reshape(terrains.CELLS, terrains.CELLS) * terrains.MAX_HEIGHT
    np.testing.assert_allclose(top, env._heights, atol=1e-6)


def test_stairs_rise_by_the_step_height():
    heights = terrains.generate("stairs", np.random.default_rng(1))
    row = heights[terrains.CELLS // 2, terrains.CELLS // 2 :]
    steps = np.unique(np.round(row, 9))
    np.testing.assert_allclose(np.diff(steps[steps < terrains.MAX_HEIGHT - 1e-9]), steps[1], rtol=1e-9)


def test_friction_is_drawn_per_reset_and_used_by_the_ground():
    env = LocomotionEnv("go1", friction=(0.2, 1.0))
    seen = []
    for seed in range(5):
        _, info = env.reset(seed=seed)
        seen.append(info["friction"])
        assert env.model.geom_friction[env._floor, 0] == info["friction"]
    assert min(seen) >= 0.2 and max(seen) <= 1.0 and len(set(seen)) == 5


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_feet_touch_the_ground_at_its_friction_and_stiffness_whatever_their_own(robot):
    env = LocomotionEnv(robot, friction=0.3)  # go1's feet: friction 0.8, a soft solimp, priority 1
    env.reset(seed=0)
    for _ in range(50):  # 1 s standing
        env.step(np.zeros(12, np.float32))
    contacts = env.data.contact[: env.data.ncon]
    assert len(contacts.dist) == 4
    np.testing.assert_array_equal(contacts.friction[:, :2], 0.3)
    np.testing.assert_array_equal(contacts.solimp, env.model.geom_solimp[[env._floor] * 4])
    feet = np.isin(env.model.geom_bodyid, env.foot_bodies)
    assert np.all(contacts.dim == max(3, env.model.geom_condim[feet].max()))  # go1's: 6, its feet's
    # loaded, the feet sink a little, not half their radius (go1's in its softer mixed contact: 47 %)
    assert np.all(-contacts.dist < 0.4 * np.asarray(env.foot_radius))


def test_commands_fixed_or_drawn():
    _, info = LocomotionEnv("go1", command=(0.3, 0.0, 0.1)).reset(seed=0)
    np.testing.assert_array_equal(info["command"], [0.3, 0.0, 0.1])
    env = LocomotionEnv("go1", command_range=((0.5, 0.6), (0, 0), (-0.1, 0.1)))
    command = env.reset(seed=1)[1]["command"]
    assert 0.5 <= command[0] <= 0.6 and command[1] == 0 and abs(command[2]) <= 0.1


def test_torque_actions_apply_the_motor_limits():
    env = LocomotionEnv("go1", action_type="torque")
    env.reset(seed=0)
    env.step(np.ones(12, np.float32))
    np.testing.assert_allclose(env.data.actuator_force, env.torque_limits)


def test_a_fall_terminates():
    env = LocomotionEnv("go1")
    env.reset(seed=0)
    env.data.qpos[3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0]  # rolled 90 degrees
    assert env.step(np.zeros(12, np.float32))[2]


@pytest.mark.parametrize(("terrain", "ends"), [("stairs", True), ("uneven", False)])
def test_an_episode_is_truncated_1_m_before_a_terrains_cliff(terrain, ends):
    env = LocomotionEnv("go1", terrain=terrain)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.zeros(12, np.float32))
    assert not (terminated or truncated or info["left_terrain"])
    top = terrains.height_at(env._heights, terrains.EDGE + 0.05, 0.0)
    env.data.qpos[:3] = [terrains.EDGE + 0.05, 0.0, top + env.standing_height]  # near the edge
    _, _, terminated, truncated, info = env.step(np.zeros(12, np.float32))
    assert not terminated and truncated == ends == info["left_terrain"]


def test_reward_prefers_tracking_the_command():
    env = LocomotionEnv("go1", command=(0.5, 0.0, 0.0), action_scale=1.0)
    env.reset(seed=0)
    controller = GaitController(env, "trot")
    walking = sum(env.step(controller.action())[1] for _ in range(100))
    env.reset(seed=0)
    standing = sum(env.step(np.zeros(12, np.float32))[1] for _ in range(100))
    assert walking > standing


@pytest.mark.parametrize("robot", ROBOTS)
def test_reward_pays_the_reference_gait_on_every_robot(robot):
    # Torques count relative to each motor's limit, so a 60 kg B2 is not fined for its weight: its reference
    # gait earned -0.36 a step with absolute torques, and PPO learned to fall at once to stop paying.
    env = LocomotionEnv(robot, command=(0.4, 0.0, 0.0), action_type="residual", gait="trot")
    env.reset(seed=0)
    rewards = [env.step(np.zeros(12))[1] for _ in range(100)]
    assert min(rewards) >= 0.0
    assert np.mean(rewards) > 0.5


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: LocomotionEnv("spot"), r"unknown robot 'spot'.*'go1'"),
        (lambda: LocomotionEnv("go1", terrain="ice"), r"unknown terrain 'ice'.*'stairs'"),
        (lambda: LocomotionEnv("go1", friction=0.0), "friction must be > 0"),
        (lambda: LocomotionEnv("go1", friction=(0.5, 0.1)), "low <= high"),
        (lambda: LocomotionEnv("go1", command=(2.0, 0.0, 0.0)), "outside command_range"),
        (lambda: LocomotionEnv("go1", noise={"lidar": 1.0}), "unknown signals"),
        (lambda: GaitController(LocomotionEnv("go1"), "gallop"), r"unknown gait 'gallop'.*'trot'"),
        (lambda: LocomotionEnv("go1", action_type="residual"), "residual action needs the reference gait"),
        (lambda: LocomotionEnv("go1", action_type="residual", gait="hop"), r"unknown gait 'hop'"),
        (lambda: LocomotionEnv("go1", gait="trot"), "give action_type='residual'"),
        (lambda: LocomotionEnv("go1", action_type="velocity"), r"action_type must be one of"),
        (lambda: LocomotionEnv("go1", payload=(0.0, 9.0)), r"payload must lie in \[0, 6\.\d\] kg"),
        (lambda: LocomotionEnv("go1", payload=-1.0), r"payload must lie in"),
        (lambda: LocomotionEnv("go1", motor_strength=(0.0, 1.0)), "motor_strength must be > 0"),
        (lambda: LocomotionEnv("go1", kd_scale=-1.0), "kd_scale must be > 0"),
        (lambda: LocomotionEnv("go1", latency=0.03), r"latency must be multiples of the 0.002 s .* 0.02 s"),
        (lambda: LocomotionEnv("go1", latency=(0.0, 0.003)), r"latency must be multiples"),
        (
            lambda: LocomotionEnv("go1", payload=(0, 1, 2)),
            r"payload must be a number or a \(low, high\) pair",
        ),
        (lambda: LocomotionEnv("go1", payload="5"), r"payload must be a number .*, got '5'"),
        (lambda: LocomotionEnv("go1", action_scale=0.0), "action_scale must be > 0"),
        (
            lambda: LocomotionEnv("go1", noise={"joint_vel": -0.1}),
            r"must be >= 0, got \{'joint_vel': -0\.1\}",
        ),
        (
            lambda: LocomotionEnv("go1", render_mode="human"),
            r"render_mode must be None or one of \['rgb_array'\]",
        ),
        (lambda: LocomotionEnv("go1", control_dt=0.0), "control_dt must be a positive multiple of 0.002 s"),
        (
            lambda: LocomotionEnv("go1", action_type="torque", kp_scale=(0.8, 1.2)),
            r"PD gains, which torque actions do not use .* got kp_scale=\(0\.8, 1\.2\)",
        ),
        (
            lambda: LocomotionEnv("go1", action_type="torque", kd_scale=np.array([0.8, 1.2])),
            r"PD gains, which torque actions do not use .* kd_scale=array",
        ),
    ],
)
def test_bad_input(make, match):
    with pytest.raises(ValueError, match=match) as err:
        make()
    assert "\n" not in str(err.value)


def test_a_non_finite_action_is_refused_and_a_blow_up_ends_the_episode():
    env = LocomotionEnv("go1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"an action must be finite, got NaN at \[3\]"):
        env.step(np.where(np.arange(12) == 3, np.nan, 0.0))
    strong = LocomotionEnv("go1", motor_strength=1e4)  # stiff beyond what the physics step resolves
    strong.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MuJoCo's own "Nan, Inf or huge value in QACC"
        _, reward, terminated, _, _ = strong.step(np.ones(12))
    assert strong.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0  # MuJoCo reset it: finite again
    assert terminated and reward == 0.0  # counted as a blow-up all the same


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_inverse_kinematics_inverts_mujoco_forward_kinematics(robot):
    env = LocomotionEnv(robot)
    controller = GaitController(env)
    m, d = env.model, env.data
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = env.standing_q + rng.uniform(-0.3, 0.3, 12)
        d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[7:] = q
        mujoco.mj_kinematics(m, d)
        for i, (ik, leg) in enumerate(zip(controller.legs, env.layout.morphology.legs, strict=True)):
            foot = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, leg.foot)]
            np.testing.assert_allclose(ik.inverse(foot), q[3 * i : 3 * i + 3], atol=1e-9)


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("gait", ["trot", "crawl"])
def test_gaits_walk_20_seconds_on_flat_ground(robot, gait):
    env = LocomotionEnv(robot, command=(0.8, -0.3, 0.2), action_scale=1.0)
    env.reset(seed=0)
    controller = GaitController(env, gait)
    forward = []
    for _ in range(round(20 / env.dt)):
        assert not env.step(controller.action())[2], "fell"
        forward.append((env.data.xmat[env.base_body].reshape(3, 3).T @ env.data.qvel[:3])[0])
    assert np.mean(forward) > 0.4 * 0.8  # it walks the way it is told, not just stands


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("gait", ["trot", "crawl"])
def test_a_zero_residual_walks_exactly_the_reference_gait(robot, gait):
    residual = gym.make(LOCOMOTION_ID[robot], action_type="residual", gait=gait, command=(0.5, 0.1, 0.1))
    reference = LocomotionEnv(robot, command=(0.5, 0.1, 0.1), action_scale=1.0)
    residual.reset(seed=4)
    reference.reset(seed=4)
    controller = GaitController(reference, gait)
    for _ in range(50):
        residual.step(np.zeros(12, np.float32))
        reference.step(controller.action())
    # equal up to the float32 rounding of the position env's actions (the residual env adds float64 targets)
    np.testing.assert_allclose(residual.unwrapped.data.qpos, reference.data.qpos, atol=1e-7)


def test_residual_actions_are_bounded_offsets_of_the_reference():
    env = LocomotionEnv("b2", action_type="residual", gait="trot", residual_scale=0.1)
    env.reset(seed=0)
    twin = GaitController(env, "trot")  # runs the same clock beside the env's own reference
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = twin.joint_targets()
        env.step(rng.uniform(-3, 3, 12).astype(np.float32))  # out-of-range actions clip to [-1, 1]
        offset = env.data.ctrl - np.clip(q, *env.joint_range.T)
        assert np.abs(offset).max() <= 0.1 + 1e-12 and np.abs(offset).max() > 0.05


def test_a_motor_command_with_the_robots_gains_is_position_control():
    position, motor = LocomotionEnv("go2"), LocomotionEnv("go2", action_type="motor")
    position.reset(seed=1)
    motor.reset(seed=1)
    rng = np.random.default_rng(1)
    robot = motor.robot
    for _ in range(30):
        a = rng.uniform(-0.3, 0.3, 12).astype(np.float32)
        q = np.clip(motor.standing_q + 0.5 * a, *motor.joint_range.T)
        command = np.stack([q, np.zeros(12), np.full(12, robot.kp), np.full(12, robot.kd), np.zeros(12)])
        assert motor.action_space.contains(command)
        position.step(a)
        _, _, _, _, info = motor.step(command)
    np.testing.assert_allclose(motor.data.qpos, position.data.qpos, atol=1e-6)
    np.testing.assert_allclose(info["clean_proprio"], position._observe()[1]["clean_proprio"], atol=1e-4)


def test_motor_feedforward_torques_clamp_at_the_limits():
    env = LocomotionEnv("b2", action_type="motor")
    env.reset(seed=0)
    zeros = np.zeros(12)
    obs, *_ = env.step(np.stack([zeros, zeros, zeros, zeros, 3 * env.torque_limits]))
    np.testing.assert_allclose(env.data.actuator_force, env.torque_limits)
    np.testing.assert_allclose(obs["last_action"], 1.0)
    with pytest.raises(ValueError, match=r"a motor command is an array \(5, 12\)"):
        env.step(np.zeros(12))
    with pytest.raises(ValueError, match="kp and kd must be >= 0"):
        env.step(np.stack([zeros, zeros, -np.ones(12), zeros, zeros]))


RANDOMISED = {"friction": (0.2, 1.0), "payload": (0.0, 20.0), "motor_strength": (0.9, 1.1),
              "kp_scale": (0.8, 1.2), "kd_scale": (0.8, 1.2), "latency": (0.0, 0.02)}  # fmt: skip


def test_dynamics_are_drawn_per_reset_within_their_ranges_and_reported():
    env = LocomotionEnv("b2", **RANDOMISED)
    draws = [env.reset(seed=seed)[1]["dynamics"] for seed in range(8)]
    for name, (lo, hi) in RANDOMISED.items():
        values = [d[name] for d in draws]
        assert all(lo <= v <= hi for v in values), name
        assert len(set(values)) > 3, name  # drawn anew, not fixed
    latency_steps = [d["latency"] / env.model.opt.timestep for d in draws]
    np.testing.assert_allclose(latency_steps, np.round(latency_steps))  # whole physics steps
    _, _, _, _, info = env.step(np.zeros(12))
    assert info["dynamics"] == draws[-1]  # the episode's values, every step
    assert "dynamics" not in env.observation_space.spaces  # for evaluation only


def test_fixed_dynamics_replay_the_default_episodes():
    default = LocomotionEnv("go1", terrain=("flat", "uneven"), friction=(0.2, 1.0))
    fixed = LocomotionEnv("go1", terrain=("flat", "uneven"), friction=(0.2, 1.0), payload=1.0, latency=0.004)
    for seed in range(3):  # a fixed value draws nothing: the same terrain, friction, command and pose
        _, a = default.reset(seed=seed)
        _, b = fixed.reset(seed=seed)
        assert (a["terrain"], a["friction"]) == (b["terrain"], b["friction"])
        np.testing.assert_array_equal(a["command"], b["command"])
        np.testing.assert_array_equal(default.data.qpos, fixed.data.qpos)
    assert b["dynamics"]["payload"] == 1.0 and b["dynamics"]["latency"] == pytest.approx(0.004)


def test_payload_is_carried_by_the_feet():
    env = LocomotionEnv("go1", payload=4.0)
    mass = float(np.sum(env.model.body_mass))  # the robot alone: the payload is added at reset
    env.reset(seed=0)
    assert np.sum(env.model.body_mass) == pytest.approx(mass + 4.0)
    for _ in range(100):  # settle standing
        _, _, _, _, info = env.step(np.zeros(12))
    support = np.sum(info["contact_force"][:, 2])  # base frame, the base level on flat ground
    assert support == pytest.approx((mass + 4.0) * 9.81, rel=0.03)


def test_motor_strength_and_gains_scale_the_force_the_motors_apply():
    env = LocomotionEnv("go1", motor_strength=1.1, kp_scale=0.8, kd_scale=1.2)
    env.reset(seed=0)
    env.step(np.full(12, 0.5))
    m, d = env.model, env.data
    mujoco.mj_forward(m, d)
    q, qd = d.qpos[7:], d.qvel[6:]
    pd = 1.1 * (0.8 * env.robot.kp * (d.ctrl - q) - 1.2 * env.robot.kd * qd)
    limit = 1.1 * env.torque_limits
    np.testing.assert_allclose(d.actuator_force, np.clip(pd, -limit, limit), rtol=1e-9, atol=1e-9)
    torque = LocomotionEnv("go1", action_type="torque", motor_strength=0.9)
    torque.reset(seed=0)
    torque.step(np.ones(12))
    mujoco.mj_forward(torque.model, torque.data)
    np.testing.assert_allclose(torque.data.actuator_force, 0.9 * torque.torque_limits)


def test_latency_delays_the_action_by_whole_physics_steps():
    def run(latency, actions):
        env = LocomotionEnv("go1", action_type="torque", latency=latency)
        env.reset(seed=0)
        return [env.step(a)[0]["proprio"] for a in actions]

    push = [np.full(12, 0.3), np.zeros(12)]
    late, idle = run(0.02, push), run(0.0, [np.zeros(12)] * 2)
    np.testing.assert_array_equal(late[0], idle[0])  # a whole step late: the first step is not pushed
    assert not np.allclose(late[1], idle[1])  # it arrives at the next one
    env = LocomotionEnv("go1", action_type="torque", latency=0.006)
    env.reset(seed=0)
    m, d = env.model, env.data
    manual = mujoco.MjData(m)
    mujoco.mj_copyData(manual, m, d)
    env.step(push[0])
    mujoco.mj_step(m, manual, nstep=3)  # three physics steps of the previous (zero) torque, then the new one
    manual.ctrl[:] = push[0].astype(np.float32) * env.torque_limits  # the env takes float32 actions
    mujoco.mj_step(m, manual, nstep=env.decimation - 3)
    np.testing.assert_array_equal(manual.qpos, d.qpos)


def test_info_has_the_true_base_velocity():
    env = LocomotionEnv("go1", command=(0.5, 0.0, 0.0), action_type="residual", gait="trot")
    env.reset(seed=0)
    for _ in range(50):
        _, _, _, _, info = env.step(np.zeros(12))
    m, d = env.model, env.data
    before, rot = d.qpos[:3].copy(), d.xmat[env.base_body].reshape(3, 3).copy()
    mujoco.mj_step(m, d)
    finite = rot.T @ (d.qpos[:3] - before) / m.opt.timestep  # one 2 ms step: the velocity barely changes
    np.testing.assert_allclose(info["base_lin_vel"], finite, atol=0.02)
    assert info["base_ang_vel"].shape == (3,)
