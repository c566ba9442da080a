"""The convex-MPC locomotion controller: gait clock, footholds, swing trajectories, MPC stance forces."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from ...timing import DEFAULT_CONTROL_DT
from ..gaits import com_offset, get_gait, leg_kinematics, stride_frequency
from ..locomotion import LocomotionEnv
from .centroidal import WEIGHTS, CentroidalMPC, rigid_body
from .friction import FrictionEstimate
from .gait import PeriodicGait
from .ground import GroundPlane
from .swing import GRAVITY, FootholdPlanner, SwingTrajectory

ROBOT_DEFAULTS: dict[str, dict[str, float | None]] = {
    "go1": {"mu": 0.3, "swing_gain": 1.5},
    "go2": {"mu": 0.3, "swing_gain": 1.5, "contact_damping": 1.0, "step_height": 0.05},
    "mini_cheetah": {"contact_damping": 1.0, "step_height": 0.08},
}
"""Robot-specific defaults of :class:`MPCController`'s ``mu``, ``swing_gain``, ``contact_damping`` and
``step_height`` (else 0.5, 1.0, 0 and None: 15 % of the leg length).

Go1 and Go2 (the two smallest legs, 0.43 m, and the fastest swings) plan with a lower friction and swing
on stiffer motors: their swing feet lag their trajectories most (16 and 23 mm, 4 and 5 % of the leg, against
B2's 2 %) and land late and fast, and their crawl's lightly loaded feet slide at the plan's pyramid corners
(``sqrt(2) mu`` of the normal force). Go2, whose feet lag most, also damps the stance legs whose feet
touch the ground at 1.5 of its motors' damping (0.5 + 1.0), which stops a landing foot sooner, and swings
lower (0.05 m, 12 % of its leg, instead of 15 %), so its feet come down slower. Mini cheetah, for which
the project's 3-7 cm stair steps are up to 18 % of the leg, swings higher (0.08 m, 21 %, above the highest
step) and damps its touching stance legs like go2: its blind crawl on stairs fell in 28 % of 50 episodes,
now 8 %. docs/environments.md has the measurements."""

_DEFAULTS = {"mu": 0.5, "swing_gain": 1.0, "contact_damping": 0.0, "step_height": None}


def _rotation_z(yaw: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 2, 2)`` planar rotations by ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


class MPCController:
    """Trot or crawl a :class:`LocomotionEnv` at its command with a centroidal convex MPC (MIT Cheetah style).

    Five parts, each one job: :class:`~pi_gym.envs.mpc.gait.PeriodicGait` (which legs are in stance now and
    over the horizon), :class:`~pi_gym.envs.mpc.swing.FootholdPlanner` (Raibert + capture point),
    :class:`~pi_gym.envs.mpc.swing.SwingTrajectory` (cubic Bezier flights),
    :class:`~pi_gym.envs.mpc.ground.GroundPlane` (the plane through the feet's last stance points: landing
    heights, the body's height and attitude reference) and :class:`~pi_gym.envs.mpc.centroidal.CentroidalMPC`
    (the ground reaction forces, a dense QP over one gait cycle, solved at ``mpc_rate`` Hz). A swing foot that
    its contact sensor finds on the ground in the second half of its swing stands from then on. Stance legs
    get ``tau = -J^T f`` with joint damping towards a foot that stays still; swing legs track their trajectory
    by joint PD on its inverse kinematics (the motor drivers' loop, held by MuJoCo at every physics step) with
    gravity, Coriolis and inertial feedforward. It reads the true state (a data generator, not an estimator)
    and is blind to the terrain: it assumes friction ``mu`` and finds the ground from its feet. Call
    :meth:`reset` after each ``env.reset()``.

    Args:
        env: A :class:`LocomotionEnv` made with :attr:`env_kwargs` (motor commands every 20 ms, elliptic
            friction cones).
        gait: ``"trot"`` or ``"crawl"``.
        mu: The friction coefficient the controller assumes (default 0.5, or the robot's in
            :data:`ROBOT_DEFAULTS`).
        horizon: MPC steps over one gait cycle.
        mpc_rate: MPC solves per second.
        step_height: Swing apex height (m); default 15 % of the leg length, or the robot's in
            :data:`ROBOT_DEFAULTS`.
        solver: The QP back-end (:data:`~pi_gym.envs.mpc.solvers.SOLVERS`).
        swing_gain: The swing legs' motor stiffness and damping, as a multiple of the robot's position-control
            gains (default 1.0, or the robot's in :data:`ROBOT_DEFAULTS`).
        stance_damping: Joint damping of stance legs, as a fraction of the robot's position-control damping.
        contact_damping: Extra joint damping of the stance legs whose feet touch the ground (their contact
            sensors), in the same unit (default 0, or the robot's in :data:`ROBOT_DEFAULTS`): it stops a
            landing foot's slide without holding up a stance foot that is still reaching for the ground.
        iteration_limit: The QP solver's iteration limit.
        weights: The MPC's state weights (:data:`~pi_gym.envs.mpc.centroidal.WEIGHTS`).
        force_weight: The MPC's weight of squared forces, per (m g)^2.
        tangential_weight: Its multiplier for the tangential forces (see :class:`CentroidalMPC`).
        min_force: The least normal force of a stance foot, as a fraction of the weight: the MPC keeps a
            foot that is about to lift loaded instead of letting the passive leg drag it.
        adapt_friction: Plan with a :class:`~pi_gym.envs.mpc.friction.FrictionEstimate` (``friction``)
            instead of ``mu``: a stance foot whose sole (found from the joints and the base, not the ground)
            slides for three control steps caps it at half the foot's measured force ratio; it recovers
            by 0.05 per second up to ``mu``.
        ground_attitude: How much of the ground plane's roll and pitch the body follows (0: level).
        ground_time_constant: Seconds of the ground plane's slope filter.
        touchdown_sensing: Stand a swing foot that touches down in the second half of its swing.
        attitude_gain: Integral action on roll and pitch (1/s): the reference is offset by this gain times
            the integrated attitude error, at most 0.3 rad.

    Attributes:
        mpc: The force QP (``solve_times``, ``failures``).
        friction: The friction estimate the MPC plans with while ``adapt_friction``.

    Example:
        >>> env = LocomotionEnv("go1", command=(0.5, 0.0, 0.0), **MPCController.env_kwargs)
        >>> obs, info = env.reset(seed=0)
        >>> controller = MPCController(env, "trot")
        >>> obs, reward, terminated, truncated, info = env.step(controller.action())
        >>> terminated, controller.info()["mpc_failures"]
        (False, 0)
    """

    env_kwargs: ClassVar[dict[str, Any]] = {
        "action_type": "motor",
        "control_dt": DEFAULT_CONTROL_DT,
        "friction_cone": "elliptic",
    }
    """The env arguments the controller needs: ``gym.make("pi_gym/B2-v0", **MPCController.env_kwargs)``."""

    def __init__(
        self,
        env: LocomotionEnv | gym.Env,
        gait: str = "trot",
        mu: float | None = None,
        horizon: int = 12,
        mpc_rate: float = 25.0,
        step_height: float | None = None,
        solver: str = "daqp",
        swing_gain: float | None = None,
        stance_damping: float = 0.5,
        contact_damping: float | None = None,
        iteration_limit: int = 1000,
        weights: Sequence[float] = WEIGHTS,
        force_weight: float = 1e-2,
        tangential_weight: float = 1.0,
        min_force: float = 0.1,
        adapt_friction: bool = True,
        ground_attitude: float = 1.0,
        ground_time_constant: float = 0.2,
        touchdown_sensing: bool = True,
        attitude_gain: float = 2.0,
    ) -> None:
        env = env.unwrapped
        robot = ROBOT_DEFAULTS.get(env.robot.name, {}) if isinstance(env, LocomotionEnv) else {}
        given = {
            "mu": mu, "swing_gain": swing_gain, "contact_damping": contact_damping, "step_height": step_height
        }  # fmt: skip
        mu, swing_gain, contact_damping, step_height = (
            robot.get(name, _DEFAULTS[name]) if value is None else value for name, value in given.items()
        )
        self.settings = {
            "controller": "mpc", "gait": gait, "mu": mu, "horizon": horizon, "mpc_rate": mpc_rate,
            "step_height": step_height, "solver": solver, "swing_gain": swing_gain,
            "stance_damping": stance_damping, "contact_damping": contact_damping, "weights": list(weights),
            "force_weight": force_weight,
            "tangential_weight": tangential_weight, "min_force": min_force,
            "adapt_friction": adapt_friction, "ground_attitude": ground_attitude,
            "ground_time_constant": ground_time_constant, "touchdown_sensing": touchdown_sensing,
            "attitude_gain": attitude_gain,
        }  # fmt: skip
        """The controller's arguments, JSON-ready (for the records of the data it generates)."""
        if not isinstance(env, LocomotionEnv) or env.action_type != "motor":
            got = (
                f"action_type={env.action_type!r}"
                if isinstance(env, LocomotionEnv)
                else f"a {type(env).__name__}"
            )
            raise ValueError(
                f"MPCController drives a LocomotionEnv made with {self.env_kwargs} "
                f"(gym.make(env_id, **MPCController.env_kwargs)); got {got}"
            )
        self.env, self.gait = env, get_gait(gait)
        self.every = max(1, round(1.0 / (mpc_rate * env.dt)))
        model = env.model
        self.legs, self.nominal, self.length = leg_kinematics(env)
        self.base_frequency = self.gait.frequency * np.sqrt(0.43 / self.length)
        self.max_stride = np.array([0.6, 0.25]) * self.length
        self.clock = PeriodicGait(self.gait, self.base_frequency)
        mass, inertia = rigid_body(model, env.standing_qpos, env.base_body)
        self.com_offset = com_offset(env)
        self.com_height = float(env.standing_height + self.com_offset[2])  # above the ground, standing
        weight = mass * GRAVITY
        self.mpc = CentroidalMPC(
            mass, inertia, horizon, 1.0 / (self.base_frequency * horizon), mu,
            (min_force * weight, 1.5 * weight), weights, force_weight, tangential_weight, solver,
            iteration_limit,
        )  # fmt: skip
        self.planner = FootholdPlanner(self.com_height, max_correction=0.15 * self.length)
        self.swing = SwingTrajectory(0.15 * self.length if step_height is None else step_height)
        joints = model.actuator_trnid[:, 0]
        self.dofs = model.jnt_dofadr[joints].reshape(4, 3)
        self.kp, self.kd = swing_gain * env.robot.kp, swing_gain * env.robot.kd  # swing legs
        self.stance_kd = stance_damping * env.robot.kd
        self.contact_kd = contact_damping * env.robot.kd  # added to stance_kd while the foot touches
        self.mu, self.adapt_friction = mu, adapt_friction
        self.friction = FrictionEstimate(mu, floor=min(0.1, mu))
        self.ramp_time = 0.5
        self.ground, self.ground_attitude = GroundPlane(ground_time_constant), ground_attitude
        self.radius = np.array(env.foot_radius)
        self.touchdown_sensing = touchdown_sensing
        self.attitude_gain, self.attitude_limit = attitude_gain, 0.3
        self.touchdown_depth = 0.01 * self.length  # aim below the ground plane: land before the stance
        self.max_lag = (0.1, 0.2)  # m, rad
        # a swing needs a few motor commands to follow its trajectory: at least 5 (0.1 s at 20 ms)
        self.max_frequency = (1.0 - self.gait.duty) / (5 * env.dt)
        self._jacobian = np.zeros((3, model.nv))
        self._leg_jacobians = np.zeros((4, 3, 3))
        self._mass_matrix = np.zeros((model.nv, model.nv))
        self.reset()

    def reset(self) -> None:
        """Start a new episode: the clock at phase 0, no warm start, the feet where they stand."""
        self.clock.reset()
        self.mpc.reset()
        self.mpc.mu = self.mu
        self.friction.reset()
        self.time, self.steps = 0.0, 0
        self.forces = np.zeros((4, 3))
        self.was_stance = np.ones(4, bool)
        self.landed = np.zeros(4, bool)
        self.liftoff = np.zeros((4, 3))
        self.footholds = np.zeros((4, 2))
        self.target: NDArray[np.float64] | None = None
        self.attitude_offset = np.zeros(2)

    def info(self) -> dict[str, Any]:
        """Counters for the env's ``info``: MPC solves, failed solves (safe fallback forces used)."""
        return {"mpc_solves": len(self.mpc.solve_times), "mpc_failures": self.mpc.failures}

    def action(self) -> NDArray[np.float64]:
        """The motor command ``(5, 12)`` for this control step (rows ``q, qd, kp, kd, tau``)."""
        env = self.env
        m, d = env.model, env.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        rot = d.xmat[env.base_body].reshape(3, 3)
        base, velocity = d.qpos[:3].copy(), d.qvel[:3].copy()
        omega = rot @ d.qvel[3:6]
        feet = d.xpos[env.foot_bodies].copy()
        yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
        command = env.command * min(1.0, self.time / self.ramp_time)
        frequency = stride_frequency(self.gait, self.base_frequency, command, self.nominal, self.max_stride)
        self.clock.frequency = min(frequency, self.max_frequency)
        self.clock.advance(env.dt)
        self.time += env.dt
        scheduled = self.clock.contact()
        lifted = self.was_stance & ~scheduled
        self.liftoff[lifted] = feet[lifted]
        self.was_stance = scheduled
        stance = self._touchdowns(scheduled)
        soles = feet - self.radius[:, None] * [0.0, 0.0, 1.0]
        if self.steps == 0:
            self.ground.reset(soles)
        self.ground.update(soles, stance, env.dt)
        command_world = _rotation_z(np.float64(yaw)) @ command[:2]
        if self.target is None:
            self.target = np.r_[base[:2], yaw]
        self.target += np.r_[command_world, command[2]] * env.dt
        hips = base[:2] + (_rotation_z(np.float64(yaw)) @ self.nominal[:, :2].T).T
        planned = self.planner.plan(
            hips,
            velocity[:2],
            command_world,
            command[2],
            self.clock.stance_time,
            self.clock.time_to_touchdown(),
        )
        moving = self.clock.swing_progress() < self.swing.travel[1] - 0.1  # then the landing point holds
        self.footholds[moving] = planned[moving]
        footholds = self.footholds
        if self.steps % self.every == 0:
            self.forces = self._stance_forces(
                rot, base, velocity, omega, soles, command, footholds, yaw, stance
            )
        self.steps += 1
        return self._motor_command(stance, rot, base, velocity, omega, feet, soles, footholds)

    def _touchdowns(self, scheduled: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Which legs stand now: the schedule's, and the swing feet that have landed early.

        A swing foot that touches the ground (the feet's contact sensors) in the second half of its swing
        stands from then on (a higher step than planned); one that finds no ground when its stance begins
        pushes on down under its stance force until it does.
        """
        if self.touchdown_sensing:
            touching = self.env.source.last_contacts[1]  # the env's, after its last physics step
            self.landed = (self.landed | (touching & (self.clock.swing_progress() > 0.5))) & ~scheduled
        return scheduled | self.landed

    def _stance_forces(self, rot, base, velocity, omega, soles, command, footholds, yaw, stance) -> NDArray:
        """Solve the MPC for the ground reaction forces (world) of the legs in stance now."""
        mpc, n = self.mpc, self.mpc.horizon
        dt = mpc.dt = 1.0 / (self.clock.frequency * n)
        roll, pitch = np.arctan2(rot[2, 1], rot[2, 2]), -np.arcsin(np.clip(rot[2, 0], -1, 1))
        com = base + rot @ self.com_offset
        # where the command says the body should be: integrated, held within max_lag of the body (MIT)
        lag = self.target[:2] - com[:2]
        self.target[:2] = com[:2] + lag * min(1.0, self.max_lag[0] / max(float(np.hypot(*lag)), 1e-9))
        turn = (self.target[2] - yaw + np.pi) % (2 * np.pi) - np.pi
        self.target[2] = yaw + np.clip(turn, -self.max_lag[1], self.max_lag[1])
        com_velocity = velocity + np.cross(omega, com - base)
        x0 = np.r_[roll, pitch, yaw, com, omega, com_velocity, GRAVITY]
        yaws = self.target[2] + command[2] * np.arange(1, n + 1) * dt
        v_ref = _rotation_z(yaws) @ command[:2]
        reference = np.zeros((n, 13))
        reference[:, 2] = yaws
        path = np.cumsum(v_ref, axis=0) * dt
        reference[:, 3:5] = self.target[:2] + path
        # integral action on roll and pitch against what the rigid body does not model (the legs' mass)
        attitude = self.ground_attitude * self.ground.attitude(float(self.target[2]))
        error = attitude - [roll, pitch]
        offset = self.attitude_offset + self.attitude_gain * error * self.every * self.env.dt
        self.attitude_offset = np.clip(offset, -self.attitude_limit, self.attitude_limit)
        reference[:, :2] = attitude + self.attitude_offset
        reference[:, 5] = self.ground.height(reference[:, 3:5]) + self.com_height
        reference[:, 8] = command[2]
        reference[:, 9:11] = v_ref
        reference[:, 12] = GRAVITY
        schedule = self.clock.schedule(n, dt)
        early = stance & ~schedule[0]  # landed early: stands until its scheduled stance begins
        schedule[:, early] |= np.arange(n)[:, None] * dt < self.clock.time_to_touchdown()[early]
        # where each foot pushes at each step: where it stands while this stance lasts; a swinging foot at
        # its foothold; a foot that lifts and lands again within the horizon under its hip by then
        same_stance = stance & np.cumprod(schedule, axis=0).astype(bool)
        points = np.empty((n, 4, 3))
        predicted = np.c_[com[:2] + path, reference[:, 5]]  # the lever arms' origin at each step
        points[..., :2] = predicted[:, None, :2] + np.einsum(
            "kab,lb->kla", _rotation_z(yaws), self.nominal[:, :2]
        )
        points[:, ~stance, :2] = footholds[~stance]
        points[..., 2] = self.ground.height(points[..., :2])
        points[same_stance] = np.broadcast_to(soles, points.shape)[same_stance]
        forces, _ = mpc.solve(x0, reference, points - predicted[:, None], schedule)
        return forces

    def _motor_command(
        self, stance, rot, base, velocity, omega, feet, soles, footholds
    ) -> NDArray[np.float64]:
        """Per-leg joint targets, gains and torques: MPC forces in stance, tracked swing trajectories."""
        env = self.env
        m, d = env.model, env.data
        # stance feet act at their soles (a rolling foot's sole stands still), swing feet move their centres
        points = np.where(stance[:, None], soles, feet)
        jacobian = self._leg_jacobians
        for leg in range(4):
            mujoco.mj_jac(m, d, self._jacobian, None, points[leg], env.foot_bodies[leg])
            jacobian[leg] = self._jacobian[:, self.dofs[leg]]
        carried = velocity + np.cross(
            omega, points - base
        )  # the points' velocities if the joints stood still
        wanted = np.zeros((4, 3, 2))  # per leg: the foot's velocity and acceleration relative to the body
        wanted[:, :, 0] = -carried  # stance: the foot stays where it is
        command = np.zeros((5, m.nu))
        command[0] = d.qpos[7:]
        # the motors hold a command for a control step: aim at the trajectory half a step ahead
        lead = 0.5 * env.dt
        progress = np.minimum(self.clock.swing_progress() + lead / self.clock.swing_time, 1.0)
        base_ahead = base + velocity * lead
        for leg in np.flatnonzero(~stance):
            landing = self.ground.height(footholds[leg]) + self.radius[leg] - self.touchdown_depth
            target = np.r_[footholds[leg], landing]
            p, v, a = self.swing.at(self.liftoff[leg], target, progress[leg], self.clock.swing_time)
            command[0, 3 * leg : 3 * leg + 3] = self.legs[leg].inverse(rot.T @ (p - base_ahead))
            wanted[leg, :, 0] += v
            wanted[leg, :, 1] = a
        joint = np.linalg.solve(jacobian, wanted)  # joint velocities and accelerations
        measured, touching = env.source.last_contacts  # the foot-force sensors (base frame)
        if self.adapt_friction:
            sole_speed = np.hypot(*(carried + np.einsum("lij,lj->li", jacobian, d.qvel[self.dofs]))[:, :2].T)
            self.mpc.mu = self.friction.update(stance & touching, sole_speed, measured @ rot.T, env.dt)
        command[1] = joint[:, :, 0].ravel()
        swing = np.repeat(~stance, 3)
        command[2] = np.where(swing, self.kp, 0.0)
        command[3] = np.where(swing, self.kd, self.stance_kd + self.contact_kd * np.repeat(touching, 3))
        mujoco.mj_fullM(m, d, self._mass_matrix)
        dofs = self.dofs.ravel()
        inertial = self._mass_matrix[dofs[:, None], dofs] @ joint[:, :, 1].ravel()
        push = -np.einsum("lji,lj->li", jacobian, self.forces).ravel()  # -J^T f
        # the legs' own gravity, Coriolis and joint friction, compensated in stance and swing alike
        own = d.qfrc_bias[dofs] - d.qfrc_passive[dofs]
        command[4] = own + np.where(swing, inertial, push)
        command[4] = np.clip(command[4], -env.torque_limits, env.torque_limits)
        if not np.all(np.isfinite(command)):  # never send NaN to the motors: hold still, damped
            zeros = np.zeros(m.nu)
            command = np.stack([d.qpos[7:], zeros, zeros, np.full(m.nu, self.kd), zeros])
        return command
