"""A fast Gymnasium MuJoCo environment of a quadruped tracking base-velocity commands on varied terrain."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ..morphology import Morphology
from ..signals import SIGNALS, Layout
from ..sources import MujocoSource
from ..timing import DEFAULT_CONTROL_DT
from . import terrain as terrains
from .gaits import GaitController, get_gait
from .robots import get_robot

COMMAND_RANGE = ((-1.0, 1.0), (-0.5, 0.5), (-0.3, 0.3))
"""Default ranges of the commanded base velocity: forward m/s, lateral m/s, yaw rate rad/s.

The paper commands base velocities in [-1, 1] m/s and yaw rates in [-0.3, 0.3] rad/s; pi-gym keeps that
forward, and half of it sideways, where legs reach less far."""

ACTION_TYPES = ("position", "torque", "residual", "motor")
"""What an action means: see :class:`LocomotionEnv`'s ``action_type``."""

MOTOR_FIELDS = ("q", "qd", "kp", "kd", "tau")
"""Rows of a motor command (``action_type="motor"``), each per joint in actuator order: target position
(rad), target velocity (rad/s), stiffness (N m / rad, >= 0), damping (N m s / rad, >= 0), feedforward torque
(N m)."""

FRICTION_CONES = ("model", "elliptic")
"""Contact friction models: ``model``, the robot model's own (go1, go2: elliptic cones with impratio 100; b2,
aliengo, mini cheetah: MuJoCo's default pyramidal cones with impratio 1, under which a loaded foot creeps
slowly under any sideways force); ``elliptic``, elliptic cones with impratio :data:`IMPRATIO` for every robot,
so that a foot inside its friction cone sticks, as MuJoCo recommends for legged robots."""

IMPRATIO = 100.0
"""Ratio of frictional to normal constraint impedance of the ``elliptic`` friction model."""

REWARD_WEIGHTS = {
    "lin_vel": 1.0,  # exp(-|v_xy - cmd_xy|^2 / 0.25), base frame
    "yaw_rate": 0.5,  # exp(-(w_z - cmd_yaw)^2 / 0.25)
    "vertical": -2.0,  # v_z^2
    "roll_pitch_rate": -0.05,  # w_x^2 + w_y^2
    "torque": -0.1,  # mean over motors of (torque / torque limit)^2: the same weight for every robot's size
    "action_rate": -0.01,  # sum of squared action changes
}
"""Weights of the velocity-tracking reward terms (each term's definition in the comment)."""


MAX_PAYLOAD_FRACTION = 0.5
"""The largest payload an env accepts, as a fraction of the robot's mass (RMA draws up to half of A1's)."""

DYNAMICS = ("friction", "payload", "motor_strength", "kp_scale", "kd_scale", "latency")
"""The dynamics drawn at every reset (``info["dynamics"]``): ground friction; payload (kg on the base);
motor strength (a factor on every motor's torque, its limit included); ``kp_scale`` and ``kd_scale`` (factors
on the joint stiffness and damping the motors apply); action latency (s after a step starts at which its
action reaches the motors; the previous action acts until then). The domain randomisation of RMA (Kumar et
al. 2021), which one proprioceptive sample cannot reveal."""


def _range(value: float | Sequence[float], name: str) -> tuple[float, float]:
    """``value``, a number or a ``(low, high)`` pair, as ``(low, high)``; a one-line error otherwise."""
    try:
        pair = np.broadcast_to(np.asarray(value, dtype=np.float64), (2,)) if np.ndim(value) < 2 else None
    except (TypeError, ValueError):
        pair = None
    if pair is None or not (np.all(np.isfinite(pair)) and pair[0] <= pair[1]) or isinstance(value, str):
        raise ValueError(f"{name} must be a number or a (low, high) pair with low <= high, got {value!r}")
    return float(pair[0]), float(pair[1])


class LocomotionEnv(gym.Env):
    """A quadruped (go1, go2, b2, aliengo, mini_cheetah) following base-velocity commands.

    Written for speed: joint PD control runs inside MuJoCo (position actuators), and one env step is one call
    of ``mj_step`` for all its physics steps. Terrain (flat, uneven boxes, pyramid stairs) and ground
    friction are drawn at every reset; commands are fixed or drawn from ranges.

    Observation (``Dict``): ``proprio``, the robot's nine proprioceptive signals as sensors would report them
    (Gaussian noise per signal if ``noise`` is given), laid out as :attr:`layout` says; ``command`` (vx, vy,
    yaw rate); ``last_action``. The PI wrappers read ``proprio`` (see :meth:`pi_source`).

    ``info`` every step: ``contact`` (foot touches anything that is not the robot, per leg LF RF LH RH),
    ``contact_force`` (N, base frame, per leg), ``foot_speed`` (horizontal speed of each foot in the world,
    m/s: a foot in contact that moves is slipping), ``clean_proprio`` (the signals without noise),
    ``command``, ``terrain``, ``friction``, ``dynamics``, ``base_lin_vel``, ``base_ang_vel`` and (from
    :meth:`step`) ``left_terrain``.

    Reward: the weighted sum of :data:`REWARD_WEIGHTS`, clipped at 0 from below (legged_gym's
    ``only_positive_rewards``: ending an episode early never pays). Termination: the base falls below 40 % of
    its standing height above the ground, tilts past 60 degrees, or the simulation diverges (MuJoCo's
    bad-acceleration reset included). Truncation: 1 m before a cliff edge, and the registered ids' limit of
    1000 steps (20 s at the default ``control_dt``).

    Example:
        >>> env = LocomotionEnv("b2", terrain="uneven", friction=(0.2, 1.0), payload=(0.0, 10.0))
        >>> obs, info = env.reset(seed=0)
        >>> obs["proprio"].shape, sorted(info["dynamics"])[:2]
        ((90,), ['friction', 'kd_scale'])

    Args:
        robot: One of :data:`~pi_gym.envs.robots.ROBOTS`.
        terrain: A terrain name, or several to draw from at each reset.
        friction: Ground friction coefficient, or a (low, high) range drawn from at each reset; > 0.
        command: A fixed command (vx, vy, yaw rate); if None, drawn from ``command_range`` at each reset.
        command_range: Ranges of vx (m/s), vy (m/s), yaw rate (rad/s).
        noise: Standard deviation of Gaussian sensor noise per signal name, e.g. ``{"joint_vel": 0.1}``.
        action_type: ``"position"`` (joint position targets, PD-tracked; actions in [-1, 1] scale
            ``action_scale`` radians around the standing pose), ``"torque"`` (actions in [-1, 1] times the
            motors' torque limits) or ``"residual"`` (the reference gait ``gait`` of
            :class:`~pi_gym.envs.gaits.GaitController` gives joint targets; actions in [-1, 1] add up to
            ``residual_scale`` radians to them, so a zero action walks exactly the reference gait) or
            ``"motor"``: the command real quadrupeds' motor drivers take, an array ``(5, 12)`` with the rows
            of :data:`MOTOR_FIELDS`; MuJoCo applies ``tau + kp (q* - q) + kd (qd* - qd)``, clamped to the
            motor's torque limit, at every 2 ms physics step until the next command (so leg control can run
            slower than the joint loop, as on the robots). ``last_action`` then holds the applied torques
            over their limits.
        action_scale: Radians per unit action in position mode.
        control_dt: Seconds per env step (a multiple of the model's 2 ms physics step; default
            :data:`~pi_gym.timing.DEFAULT_CONTROL_DT`).
        gait: The reference gait of residual mode (``"trot"``, ``"crawl"``); only for residual actions.
        residual_scale: Radians per unit action in residual mode: the bound of the policy's offset.
        friction_cone: The contact friction model, one of :data:`FRICTION_CONES`.
        payload: Mass (kg) added to the base, or a (low, high) range drawn from at each reset; from 0 to
            :data:`MAX_PAYLOAD_FRACTION` of the robot's mass.
        motor_strength: Factor on every motor's torque and torque limit, or a range; > 0.
        kp_scale: Factor on the joint stiffness the motors apply (position and residual actions: the
            robot's ``kp``; motor commands: their ``kp``), or a range; > 0.
        kd_scale: The same for the joint damping.
        latency: Seconds from a step's start until its action reaches the motors, or a range; a multiple of
            the 2 ms physics step from 0 to ``control_dt``. Each draw is a whole number of physics steps.

    ``info["dynamics"]`` holds the values drawn for the episode (:data:`DYNAMICS`), for evaluation only: no
    observation contains them. ``info["base_lin_vel"]`` and ``info["base_ang_vel"]`` are the base's true
    velocities (m/s, rad/s, base frame), which a blind robot does not sense either.

    Attributes:
        standing_qpos: The standing pose (``qpos``: base position, quaternion, joints) on flat ground.
        standing_q: Its joint angles, in actuator order.
        standing_height: Base height of the standing pose above the ground (m).
        base_body: MuJoCo body id of the base (trunk).
        foot_bodies: MuJoCo body ids of the feet, in leg order (LF, RF, LH, RH).
        foot_radius: Radius of each foot's contact sphere (m).
        torque_limits: Each motor's torque limit (N m), in actuator order.
        joint_range: Each actuated joint's (low, high) angle limits (rad), ``(12, 2)``; infinite if unlimited.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": round(1 / DEFAULT_CONTROL_DT),
    }

    def __init__(
        self,
        robot: str = "go1",
        terrain: str | Sequence[str] = "flat",
        friction: float | Sequence[float] = 1.0,
        command: Sequence[float] | None = None,
        command_range: Sequence[Sequence[float]] = COMMAND_RANGE,
        noise: Mapping[str, float] | None = None,
        action_type: str = "position",
        action_scale: float = 0.5,
        control_dt: float = DEFAULT_CONTROL_DT,
        gait: str | None = None,
        residual_scale: float = 0.2,
        friction_cone: str = "model",
        payload: float | Sequence[float] = 0.0,
        motor_strength: float | Sequence[float] = 1.0,
        kp_scale: float | Sequence[float] = 1.0,
        kd_scale: float | Sequence[float] = 1.0,
        latency: float | Sequence[float] = 0.0,
        render_mode: str | None = None,
    ) -> None:
        self.robot = get_robot(robot)
        self.terrains = tuple(
            terrains.check_terrain(t) for t in ([terrain] if isinstance(terrain, str) else terrain)
        )
        if not self.terrains:
            raise ValueError("give at least one terrain")
        self.friction_range = _range(friction, "friction")
        if self.friction_range[0] <= 0:
            raise ValueError(f"friction must be > 0, got {friction!r}")
        self.command_range = tuple(_range(r, "command_range entry") for r in command_range)
        if len(self.command_range) != 3:
            raise ValueError(f"command_range needs 3 ranges (vx, vy, yaw rate), got {command_range!r}")
        self.fixed_command = None if command is None else np.asarray(command, dtype=np.float64)
        if self.fixed_command is not None:
            if self.fixed_command.shape != (3,):
                raise ValueError(f"command must be (vx, vy, yaw rate), got {command!r}")
            outside = [
                i
                for i, (v, (lo, hi)) in enumerate(zip(self.fixed_command, self.command_range, strict=True))
                if not lo <= v <= hi
            ]
            if outside:
                raise ValueError(f"command {command!r} is outside command_range {self.command_range}")
        if action_type not in ACTION_TYPES:
            raise ValueError(f"action_type must be one of {list(ACTION_TYPES)}, got {action_type!r}")
        if (gait is None) == (action_type == "residual"):
            raise ValueError(
                "a residual action needs the reference gait it adds to, e.g. gait='trot'"
                if gait is None
                else f"gait={gait!r} is the reference of residual actions; give action_type='residual'"
            )
        if gait is not None:
            get_gait(gait)  # an unknown gait lists the valid ones before the model is built
        if not residual_scale > 0:
            raise ValueError(f"residual_scale must be > 0 radians, got {residual_scale!r}")
        if friction_cone not in FRICTION_CONES:
            raise ValueError(f"friction_cone must be one of {list(FRICTION_CONES)}, got {friction_cone!r}")
        self.friction_cone = friction_cone
        if not action_scale > 0:
            raise ValueError(f"action_scale must be > 0, got {action_scale!r}")
        self.action_type, self.action_scale = action_type, float(action_scale)
        self.residual_scale = float(residual_scale)
        unknown = sorted(set(noise or {}) - set(SIGNALS))
        if unknown:
            raise ValueError(f"noise given for unknown signals {unknown}; signals are {list(SIGNALS)}")
        negative = {s: std for s, std in (noise or {}).items() if not std >= 0}
        if negative:
            raise ValueError(f"noise standard deviations must be >= 0, got {negative}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode

        self.model = self._build_model()
        self.data = mujoco.MjData(self.model)
        self.decimation = round(control_dt / self.model.opt.timestep)
        if self.decimation < 1 or abs(self.decimation * self.model.opt.timestep - control_dt) > 1e-9:
            raise ValueError(
                f"control_dt must be a positive multiple of {self.model.opt.timestep} s, got {control_dt}"
            )
        self.dt = self.decimation * self.model.opt.timestep
        self.metadata = {**self.metadata, "render_fps": round(1 / self.dt)}
        self._check_dynamics(payload, motor_strength, kp_scale, kd_scale, latency)
        self.layout = Layout(tuple(SIGNALS), Morphology.from_mujoco(self.model))
        self.source = MujocoSource(self.model, self.layout)
        self._noise_std = np.concatenate(
            [
                np.full(int(np.prod(self.layout.shape(s))), (noise or {}).get(s, 0.0))
                for s in self.layout.signals
            ]
        )
        self._noise_std[np.concatenate([self.layout.padded(s).ravel() for s in self.layout.signals])] = 0.0
        self.standing_qpos = self._standing_pose()
        self.standing_q = self.standing_qpos[7:]
        self.standing_height = float(self.standing_qpos[2])
        nu = self.model.nu
        self.base_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, self.layout.morphology.base)
        self.foot_bodies = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, leg.foot)
            for leg in self.layout.morphology.legs
        ]
        self.foot_radius = [self._sphere_radius(foot) for foot in self.foot_bodies]
        self._velocity = np.zeros(6)
        self._foot_speed = np.zeros(len(self.foot_bodies))
        if action_type == "motor":
            low = np.stack([self.joint_range[:, 0], *np.full((3, nu), -np.inf), -self.torque_limits])
            low[2:4] = 0.0
            high = np.stack([self.joint_range[:, 1], *np.full((3, nu), np.inf), self.torque_limits])
            self.action_space = spaces.Box(low, high, dtype=np.float64)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (nu,), np.float32)
        self.observation_space = spaces.Dict(
            {
                "proprio": spaces.Box(-np.inf, np.inf, (self.layout.size,), np.float64),
                "command": spaces.Box(-np.inf, np.inf, (3,), np.float64),
                "last_action": spaces.Box(-1.0, 1.0, (nu,), np.float32),
            }
        )
        self._terrain_name = self.terrains[0]
        self._heights = np.zeros((terrains.CELLS, terrains.CELLS))
        self._cliff = False
        self._command = np.zeros(3)
        self._friction = self.friction_range[0]
        self._last_action = np.zeros(nu, dtype=np.float32)
        self._renderer: mujoco.Renderer | None = None
        self._nominal = {
            "body_mass": self.model.body_mass[self.base_body],
            "body_inertia": self.model.body_inertia[self.base_body].copy(),
            "gainprm": self.model.actuator_gainprm[:, 0].copy(),
            "biasprm": self.model.actuator_biasprm[:, 1:3].copy(),
            "forcerange": self.model.actuator_forcerange.copy(),
        }
        self.dynamics = {"friction": self._friction, "payload": 0.0, "motor_strength": 1.0, "kp_scale": 1.0,
                         "kd_scale": 1.0, "latency": 0.0}  # fmt: skip
        """The dynamics of the current episode (:data:`DYNAMICS`): what ``info["dynamics"]`` reports."""
        self._gain_scale = np.ones(2)
        self._latency_steps = 0
        self.reference = None if gait is None else GaitController(self, gait)
        """The reference gait of residual actions (None in the other modes)."""

    def _check_dynamics(self, payload: Any, strength: Any, kp: Any, kd: Any, latency: Any) -> None:
        """Validate and keep the ranges of the dynamics drawn at each reset (:data:`DYNAMICS`)."""
        mass = float(np.sum(self.model.body_mass))
        self.payload_range = _range(payload, "payload")
        if self.payload_range[0] < 0 or self.payload_range[1] > MAX_PAYLOAD_FRACTION * mass:
            raise ValueError(
                f"payload must lie in [0, {MAX_PAYLOAD_FRACTION * mass:.1f}] kg ({MAX_PAYLOAD_FRACTION:.0%} "
                f"of {self.robot.name}'s {mass:.1f} kg), got {payload!r}"
            )
        self.factor_ranges = {}
        for name, value in (("motor_strength", strength), ("kp_scale", kp), ("kd_scale", kd)):
            self.factor_ranges[name] = _range(value, name)
            if self.factor_ranges[name][0] <= 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        gains = (self.factor_ranges["kp_scale"], self.factor_ranges["kd_scale"])
        if self.action_type == "torque" and gains != ((1.0, 1.0),) * 2:
            raise ValueError(
                "kp_scale and kd_scale scale the motors' PD gains, which torque actions do not use (give "
                f"them with position, residual or motor actions); got kp_scale={kp!r}, kd_scale={kd!r}"
            )
        step = self.model.opt.timestep
        lo, hi = _range(latency, "latency")
        steps = (lo / step, hi / step)
        if lo < 0 or hi > self.dt + 1e-9 or any(abs(k - round(k)) > 1e-6 for k in steps):
            raise ValueError(
                f"latency must be multiples of the {step} s physics step from 0 to control_dt = {self.dt} s, "
                f"got {latency!r}"
            )
        self.latency_range = (round(steps[0]), round(steps[1]))

    def _draw_dynamics(self, rng: np.random.Generator) -> None:
        """Draw the episode's payload, motor strength, gains and latency, and write them into the model.

        A fixed value is not drawn, so envs without a range replay the episodes they always did.
        """
        m, nominal = self.model, self._nominal

        def draw(lo: float, hi: float) -> float:
            return float(rng.uniform(lo, hi)) if hi > lo else lo

        payload = draw(*self.payload_range)
        factors = {name: draw(*r) for name, r in self.factor_ranges.items()}
        lo, hi = self.latency_range
        self._latency_steps = int(rng.integers(lo, hi + 1)) if hi > lo else lo
        base = self.base_body
        m.body_mass[base] = nominal["body_mass"] + payload
        m.body_inertia[base] = nominal["body_inertia"] * m.body_mass[base] / nominal["body_mass"]
        strength = factors["motor_strength"]
        self._gain_scale = np.array([factors["kp_scale"], factors["kd_scale"]]) * strength
        m.actuator_gainprm[:, 0] = nominal["gainprm"] * (strength if self.action_type in ("torque", "motor")
                                                        else strength * factors["kp_scale"])  # fmt: skip
        m.actuator_biasprm[:, 1:3] = nominal["biasprm"] * self._gain_scale
        m.actuator_forcerange[:] = nominal["forcerange"] * strength
        if self.payload_range[1] > 0:  # the mass changed: the constants MuJoCo derives from it follow
            mujoco.mj_setConst(m, self.data)
        self.dynamics = {
            "friction": self._friction, "payload": payload, **factors,
            "latency": self._latency_steps * m.opt.timestep,
        }  # fmt: skip

    @property
    def command(self) -> NDArray[np.float64]:
        """The current episode's command (vx m/s, vy m/s, yaw rate rad/s), a copy."""
        return self._command.copy()

    # -- model ---------------------------------------------------------------------------------------------

    def _build_model(self) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_file(str(self.robot.xml))
        size = terrains.SIZE / 2
        spec.add_hfield(
            name="terrain",
            size=[size, size, terrains.MAX_HEIGHT, 0.1],
            nrow=terrains.CELLS,
            ncol=terrains.CELLS,
            userdata=np.zeros(terrains.CELLS**2),
        )
        world = spec.worldbody
        world.add_light(pos=[0, 0, 4], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
        # The ground outranks every robot geom, so each contact with it takes the ground's solref and solimp
        # (go1's feet carry priority 1: tied with a priority-1 ground, MuJoCo averaged their solimp into a
        # softer one under which its loaded feet sank half their radius). Its condim and its torsional and
        # rolling friction are the largest of its own and the robot's, MuJoCo's rule for tied geoms (go1's
        # feet: condim 6, 0.02 and 0.01); its sliding friction is the env's.
        colliding = [geom for geom in spec.geoms if geom.contype or geom.conaffinity]
        priority = 1 + max((geom.priority for geom in colliding), default=0)
        condim = max([3, *(geom.condim for geom in colliding)])
        spin = np.max([[0.005, 0.0001], *(geom.friction[1:] for geom in colliding)], axis=0)
        for name, kind in (("floor", mujoco.mjtGeom.mjGEOM_PLANE), ("terrain", mujoco.mjtGeom.mjGEOM_HFIELD)):
            geom = world.add_geom(
                name=name, type=kind, priority=priority, condim=condim, friction=[1.0, *spin],
                rgba=[0.5, 0.55, 0.6, 1.0], size=[size, size, 0.1],
            )  # fmt: skip
            if kind == mujoco.mjtGeom.mjGEOM_HFIELD:
                geom.hfieldname = "terrain"
        limits = []
        for actuator in spec.actuators:  # the motor's torque limit: its force range, else its control range
            ranged = actuator.forcerange[1] > actuator.forcerange[0]
            limited = actuator.forcelimited == mujoco.mjtLimited.mjLIMITED_TRUE or (
                actuator.forcelimited == mujoco.mjtLimited.mjLIMITED_AUTO and ranged
            )
            limits.append(
                float(actuator.forcerange[1]) if limited else float(np.max(np.abs(actuator.ctrlrange)))
            )
        if self.action_type != "torque":  # the motor's PD loop inside MuJoCo, its torque clamped at the limit
            for actuator, limit in zip(spec.actuators, limits, strict=True):
                if self.action_type == "motor":  # force = ctrl - kp q - kd qd, the gains set at every command
                    actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
                    actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
                    actuator.gainprm[:3] = [1.0, 0.0, 0.0]
                    actuator.biasprm[:3] = [0.0, 0.0, 0.0]
                else:
                    actuator.set_to_position(kp=self.robot.kp, kv=self.robot.kd)
                actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                actuator.forcerange = [-limit, limit]
                actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        if self.friction_cone == "elliptic":  # friction without creep (see FRICTION_CONES)
            spec.option.cone, spec.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, IMPRATIO
        model = spec.compile()
        self.torque_limits = np.asarray(limits)
        self._floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self._terrain_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain")
        joints = model.actuator_trnid[:, 0]
        self.joint_range = np.where(
            model.jnt_limited[joints, None], model.jnt_range[joints], [-np.inf, np.inf]
        )
        return model

    def _sphere_radius(self, body: int) -> float:
        """Radius of the largest sphere geom of a body (a foot), 0 if it has none."""
        m = self.model
        geoms = range(m.body_geomadr[body], m.body_geomadr[body] + m.body_geomnum[body])
        return max(
            (float(m.geom_size[g, 0]) for g in geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE),
            default=0.0,
        )

    def _standing_pose(self) -> NDArray[np.float64]:
        """The standing ``qpos``: the robot's stance joint angles, base high enough for the feet to touch."""
        m = self.model
        qpos = m.key("home").qpos.copy()
        if self.robot.stand is not None:
            qpos[7:] = np.tile(self.robot.stand, m.nu // 3)
        qpos[:3] = 0.0
        data = mujoco.MjData(m)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(m, data)
        lowest = 0.0
        for leg in self.layout.morphology.legs:
            body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, leg.foot)
            lowest = min(lowest, data.xpos[body, 2] - self._sphere_radius(body))
        qpos[2] = -lowest
        return qpos

    def pi_source(self) -> tuple[Morphology, dict[str, tuple[str, NDArray[np.int64]]]]:
        """Where the PI wrappers read each signal: the (noisy) ``proprio`` observation."""
        spec = {}
        for signal, sl in self.layout.slices().items():
            index = np.arange(sl.start, sl.stop).reshape(self.layout.shape(signal))
            index[self.layout.padded(signal)] = -1
            spec[signal] = ("proprio", index if SIGNALS[signal].per_leg else index.reshape(3))
        return self.layout.morphology, spec

    # -- episode -------------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw terrain, friction and command, and place the robot standing at the origin."""
        super().reset(seed=seed)
        rng = self.np_random
        m, d = self.model, self.data
        self._terrain_name = self.terrains[rng.integers(len(self.terrains))]
        self._heights = terrains.generate(self._terrain_name, rng)
        self._cliff = terrains.ends_in_cliff(self._heights)
        m.hfield_data[:] = (self._heights / terrains.MAX_HEIGHT).ravel()
        solid = self._terrain_name != "flat"
        m.geom_contype[self._terrain_geom] = m.geom_conaffinity[self._terrain_geom] = int(solid)
        m.geom_rgba[self._terrain_geom, 3] = float(solid)
        self._friction = float(rng.uniform(*self.friction_range))
        m.geom_friction[[self._floor, self._terrain_geom], 0] = self._friction
        self._command = (
            self.fixed_command.copy()
            if self.fixed_command is not None
            else np.array([rng.uniform(lo, hi) for lo, hi in self.command_range])
        )
        self._draw_dynamics(rng)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.standing_qpos
        d.qpos[2] += terrains.height_at(self._heights, 0.0, 0.0)
        d.qpos[7:] += rng.uniform(-0.05, 0.05, m.nq - 7)
        d.ctrl[:] = 0.0 if self.action_type in ("torque", "motor") else self.standing_q
        if self.action_type == "motor":
            m.actuator_biasprm[:, 1:3] = 0.0
        if self.reference is not None:
            self.reference.reset()
        mujoco.mj_forward(m, d)
        self._last_action[:] = 0.0
        return self._observe()

    def step(self, action: NDArray[np.floating]):
        """Apply the action for ``control_dt`` seconds of physics (after the episode's latency)."""
        m, d = self.model, self.data
        if self.action_type != "motor":
            action = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
            if action.shape != (m.nu,):
                raise ValueError(f"expected an action of shape ({m.nu},), got {action.shape}")
            if not np.all(np.isfinite(action)):
                raise ValueError(
                    f"an action must be finite, got NaN at {np.flatnonzero(np.isnan(action)).tolist()}"
                )
        else:
            action = self._check_motor_command(action)
        if self._latency_steps:  # the previous action acts until this one reaches the motors
            mujoco.mj_step(m, d, nstep=self._latency_steps)
        if self.action_type == "motor":
            self._motor_command(action)
        elif self.action_type == "position":
            d.ctrl[:] = np.clip(self.standing_q + self.action_scale * action, *self.joint_range.T)
        elif self.reference is not None:
            target = self.reference.joint_targets() + self.residual_scale * action.astype(np.float64)
            d.ctrl[:] = np.clip(target, *self.joint_range.T)
        else:
            d.ctrl[:] = action * self.torque_limits
        if self.decimation > self._latency_steps:
            mujoco.mj_step(m, d, nstep=self.decimation - self._latency_steps)
        # MuJoCo resets the data itself on a blow-up (finite again), counting it as a bad-acceleration warning
        bad_acceleration = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
        diverged = bad_acceleration or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))
        previous = self._last_action.copy()
        motor = self.action_type == "motor"
        self._last_action[:] = np.clip(d.actuator_force / self.torque_limits, -1, 1) if motor else action
        obs, info = self._observe()
        upright = d.xmat[self.base_body, 8]
        height = d.qpos[2] - terrains.height_at(self._heights, d.qpos[0], d.qpos[1])
        terminated = bool(diverged or upright < 0.5 or height < 0.4 * self.standing_height)
        # a terrain that ends in a cliff (the stairs' top) ends the episode 1 m before its edge: not a fall
        left = bool(self._cliff and np.max(np.abs(d.qpos[:2])) > terrains.EDGE)
        info["left_terrain"] = left
        return obs, (0.0 if diverged else self._reward(previous)), terminated, left and not terminated, info

    def _check_motor_command(self, command: NDArray[np.floating]) -> NDArray[np.float64]:
        """A motor command as a float array, refused unless it is ``(5, nu)``, finite, with gains >= 0."""
        nu = self.model.nu
        command = np.asarray(command, dtype=np.float64)
        if command.shape != (len(MOTOR_FIELDS), nu):
            raise ValueError(
                f"a motor command is an array ({len(MOTOR_FIELDS)}, {nu}) with rows {MOTOR_FIELDS}, "
                f"got shape {command.shape}"
            )
        if not np.all(np.isfinite(command)):
            raise ValueError("a motor command must be finite, got NaN or infinity")
        kp, kd = command[2], command[3]
        if np.any(kp < 0) or np.any(kd < 0):
            raise ValueError(f"motor gains kp and kd must be >= 0, got kp={kp}, kd={kd}")
        return command

    def _motor_command(self, command: NDArray[np.float64]) -> None:
        """Write a motor command (rows :data:`MOTOR_FIELDS`) into the actuators' gains and controls."""
        m = self.model
        q, qd, kp, kd, tau = command
        m.actuator_biasprm[:, 1] = -kp * self._gain_scale[0]
        m.actuator_biasprm[:, 2] = -kd * self._gain_scale[1]
        kp_q = kp * q * self._gain_scale[0] / self.dynamics["motor_strength"]
        kd_qd = kd * qd * self._gain_scale[1] / self.dynamics["motor_strength"]
        self.data.ctrl[:] = np.clip(tau, -self.torque_limits, self.torque_limits) + kp_q + kd_qd

    def _observe(self) -> tuple[dict[str, NDArray], dict[str, Any]]:
        d = self.data
        clean = self.source.read(d, np.zeros(self.layout.size))
        noisy = (
            clean + self._noise_std * self.np_random.standard_normal(clean.shape)
            if self._noise_std.any()
            else clean
        )
        forces, touching = self.source.last_contacts  # found while reading foot_force
        for i, (foot, radius) in enumerate(zip(self.foot_bodies, self.foot_radius, strict=True)):
            # the horizontal velocity of the bottom of the foot sphere: zero while it rolls without slipping
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_XBODY, foot, self._velocity, 0)
            w, v = self._velocity[:3], self._velocity[3:]
            self._foot_speed[i] = np.hypot(v[0] - radius * w[1], v[1] + radius * w[0])
        obs = {"proprio": noisy, "command": self._command.copy(), "last_action": self._last_action.copy()}
        rot = d.xmat[self.base_body].reshape(3, 3)
        info = {
            "contact": touching,
            "contact_force": forces,
            "foot_speed": self._foot_speed.copy(),
            "clean_proprio": clean,
            "command": self._command.copy(),
            "terrain": self._terrain_name,
            "friction": self._friction,
            "dynamics": dict(self.dynamics),
            "base_lin_vel": rot.T @ d.qvel[:3],
            "base_ang_vel": d.qvel[3:6].copy(),
        }
        return obs, info

    def _reward(self, previous: NDArray) -> float:
        d = self.data
        rot = d.xmat[self.base_body].reshape(3, 3)
        v = rot.T @ d.qvel[:3]
        w = d.qvel[3:6]
        cmd = self._command
        terms = {
            "lin_vel": np.exp(-np.sum((v[:2] - cmd[:2]) ** 2) / 0.25),
            "yaw_rate": np.exp(-((w[2] - cmd[2]) ** 2) / 0.25),
            "vertical": v[2] ** 2,
            "roll_pitch_rate": w[0] ** 2 + w[1] ** 2,
            "torque": float(np.mean((d.actuator_force / self.torque_limits) ** 2)),
            "action_rate": float(np.sum((self._last_action - previous) ** 2)),
        }
        return max(0.0, float(sum(REWARD_WEIGHTS[k] * v for k, v in terms.items())))

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame from a camera following the robot (needs an OpenGL backend, e.g. MUJOCO_GL=egl)."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, 240, 320)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = self.data.qpos[:3]
        camera.distance, camera.azimuth, camera.elevation = 1.5 + 2 * self.standing_height, 120.0, -20.0
        self._renderer.update_scene(self.data, camera)
        return self._renderer.render()

    def close(self) -> None:
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
