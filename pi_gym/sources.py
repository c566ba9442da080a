"""Where raw proprioception comes from: MuJoCo state read the way a robot senses it, or an env's observation.

A source fills one sample vector (see :class:`~pi_gym.signals.Layout`) per call and leaves padded scalars
alone; it knows nothing about images.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numba import njit
from numpy.typing import ArrayLike, NDArray

from .adapters import find_adapter, mujoco_state
from .morphology import Morphology
from .signals import SIGNALS, Layout, check_signals

if TYPE_CHECKING:
    from .bounds import Bounds

ObservationSpec = Mapping[str, tuple[str | None, ArrayLike]]
"""Where each signal sits in an env's own observation: ``signal -> (key, indices)``, see ObservationSource."""

SAMPLE_KEY = "proprio"
"""The key of the raw sample in a PI observation and, with pass-through entries, in a ProprioObservation."""

OBSERVATION_KEY = "observation"
"""The one pass-through name of an env whose observation is not a ``Dict``: that whole observation."""

WINDOW_KEY = "proprio_window"
"""The input of a contact head of raw windows: the last ``w`` samples ``(B, w, n_features)``, oldest first."""

_KINEMATIC = ("joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_vel")
"""The signals :func:`_legs_kernel` fills, in the order of its ``starts``."""


@njit(cache=True, nogil=True)
def _legs_kernel(
    buf,
    starts,
    joint_slots,
    qadr,
    dadr,
    qpos,
    qvel,
    qfrc,
    xpos,
    xmat,
    cvel,
    subtree_com,
    base,
    root,
    feet,
    offsets,
    cells,
    tips,
):  # pragma: no cover - compiled
    """Joint and foot signals into ``buf`` at ``starts`` (-1: not observed), from MuJoCo's kinematics.

    Foot tips are ``xpos + xmat @ offset`` (also written to ``tips``, world frame), taken relative to the base
    origin in the base frame. Their velocity relative to the base frame is
    ``(v_foot - v_base) + (w_foot - w_base) x (tip - c)``, from MuJoCo's spatial velocities ``cvel = [w, v]``
    at the root's subtree centre of mass ``c``, in the base frame too.
    """
    for k, source in enumerate((qpos, qvel, qfrc)):
        if starts[k] >= 0:
            for n in range(joint_slots.shape[0]):
                buf[starts[k] + joint_slots[n]] = source[qadr[n] if k == 0 else dadr[n]]
    rot, o, c = xmat[base], xpos[base], subtree_com[root]
    for n in range(feet.shape[0]):
        f = feet[n]
        m = xmat[f]
        off = offsets[n]
        tip = [
            xpos[f, i] + m[3 * i] * off[0] + m[3 * i + 1] * off[1] + m[3 * i + 2] * off[2] for i in range(3)
        ]
        tips[n, 0], tips[n, 1], tips[n, 2] = tip[0], tip[1], tip[2]
        w0, w1, w2 = cvel[f, 0] - cvel[base, 0], cvel[f, 1] - cvel[base, 1], cvel[f, 2] - cvel[base, 2]
        r0, r1, r2 = tip[0] - c[0], tip[1] - c[1], tip[2] - c[2]
        v0 = cvel[f, 3] - cvel[base, 3] + w1 * r2 - w2 * r1
        v1 = cvel[f, 4] - cvel[base, 4] + w2 * r0 - w0 * r2
        v2 = cvel[f, 5] - cvel[base, 5] + w0 * r1 - w1 * r0
        p0, p1, p2 = tip[0] - o[0], tip[1] - o[1], tip[2] - o[2]
        for j in range(3):  # into the base frame: R^T v, with R = xmat[base] stored row by row
            if starts[3] >= 0:
                buf[starts[3] + 3 * cells[n] + j] = rot[j] * p0 + rot[3 + j] * p1 + rot[6 + j] * p2
            if starts[4] >= 0:
                buf[starts[4] + 3 * cells[n] + j] = rot[j] * v0 + rot[3 + j] * v1 + rot[6 + j] * v2


ESTIMATE_RCOND = 0.05
"""Singular values of a leg's Jacobian below this fraction of its largest are dropped by the force estimate.

A force along such a direction (along a stretched leg) barely loads the joints, so the torques cannot tell it:
it is left out rather than amplified from torque noise (0.5 N m at 5 % of a 0.5 m lever would be 20 N)."""


@njit(cache=True, nogil=True)
def _force_estimate_kernel(
    out, jac, dofs, bias, actuator, passive, rot, rcond
):  # pragma: no cover - compiled
    """Per leg, the foot force ``f`` (base frame) with ``J^T f = bias - actuator - passive`` on its dofs.

    ``jac`` holds each foot tip's translation Jacobian ``(n_legs, 3, nv)``, world frame; ``dofs`` each leg's
    dof addresses, -1 where the leg has fewer than three. ``f`` is the least-squares, minimum-norm solution
    ``pinv(J^T) load``, singular values below ``rcond`` times the largest dropped, rotated by ``R^T``. Where
    ``|det J| >= rcond |J|_F^3`` no singular value is dropped (``s_min / s_max >= |det J| / s_max^3``), and
    Cramer's rule gives the same ``f`` without an SVD.
    """
    jt, load, f = np.zeros((3, 3)), np.zeros(3), np.zeros(3)
    for n in range(jac.shape[0]):
        jt[:], load[:] = 0.0, 0.0
        for k in range(dofs.shape[1]):
            dof = dofs[n, k]
            if dof >= 0:
                for i in range(3):
                    jt[k, i] = jac[n, i, dof]
                load[k] = bias[dof] - actuator[dof] - passive[dof]
        c0 = jt[1, 1] * jt[2, 2] - jt[1, 2] * jt[2, 1]  # cofactors of the first row
        c1 = jt[1, 2] * jt[2, 0] - jt[1, 0] * jt[2, 2]
        c2 = jt[1, 0] * jt[2, 1] - jt[1, 1] * jt[2, 0]
        det = jt[0, 0] * c0 + jt[0, 1] * c1 + jt[0, 2] * c2
        if abs(det) >= rcond * np.sum(jt * jt) ** 1.5:
            for i in range(3):  # f_i = det(J^T with column i replaced by load) / det
                a, b = (i + 1) % 3, (i + 2) % 3
                f[i] = (
                    load[0] * (jt[1, a] * jt[2, b] - jt[1, b] * jt[2, a])
                    + load[1] * (jt[2, a] * jt[0, b] - jt[2, b] * jt[0, a])
                    + load[2] * (jt[0, a] * jt[1, b] - jt[0, b] * jt[1, a])
                ) / det
        else:
            f[:] = np.linalg.pinv(jt, rcond) @ load
        for j in range(3):  # into the base frame: R^T f, with R = xmat[base] stored row by row
            out[n, j] = rot[j] * f[0] + rot[3 + j] * f[1] + rot[6 + j] * f[2]


def _body_id(model: mujoco.MjModel, body: str | int, what: str) -> int:
    if isinstance(body, int | np.integer):
        if not 0 <= body < model.nbody:
            raise ValueError(f"{what}: body id {body} is outside the model's {model.nbody} bodies")
        return int(body)
    found = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if found < 0:
        raise ValueError(f"{what}: the model has no body named {body!r}")
    return found


class MujocoSource:
    """Proprioception from a MuJoCo ``MjModel`` / ``MjData``, whether or not the model has sensors.

    Joint angles and velocities come from the joint state; foot positions and velocities relative to the base
    from the leg kinematics (``J(q) dq`` of each leg's own joints), all in the base frame; the gyroscope and
    accelerometer from the base (or its IMU site) motion, the accelerometer as specific force (+9.81 m/s^2 up
    at rest); joint torques from the actuator forces; foot forces from the contacts with anything that is not
    the robot of each foot's rigid link (the foot body and the bodies it is welded to, up to the first one
    that moves on a joint: a shank with a foot sphere counts as a whole, as a force estimate from joint
    torques would see it). The foot force estimate is what a robot without foot sensors computes from its
    joint torques and leg kinematics (Fink et al. 2020), quasi-statically: per leg, with ``J`` the Jacobian of
    the foot tip with respect to the leg's own dofs, ``J^T f = qfrc_bias - qfrc_actuator - qfrc_passive`` on
    those dofs (MuJoCo's Coriolis and gravity forces, the motor torques, the joint damping), solved by
    least squares (see :data:`ESTIMATE_RCOND`); it leaves out the inertia ``M qacc``, so a swinging leg
    reads its own acceleration as a force. Kinematics are recomputed at the current state before reading, so
    every signal describes the same instant; the torques and the contacts (``foot_force``), and the bias and
    damping forces of the estimate, are those of the last forward pass (``mj_step``'s, at the start of its
    last physics step).

    Args:
        model: The MuJoCo model.
        layout: Signals and morphology; every leg needs its ``joints`` and ``foot``.
    """

    def __init__(self, model: mujoco.MjModel, layout: Layout) -> None:
        morph: Morphology = layout.morphology
        self.layout = layout
        self._base = _body_id(model, morph.base, "base")
        self._root = int(model.body_rootid[self._base])
        if morph.imu_site is not None:
            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, morph.imu_site)
            if site < 0:
                raise ValueError(f"imu_site: the model has no site named {morph.imu_site!r}")
            self._imu = (int(mujoco.mjtObj.mjOBJ_SITE), site)
        else:
            self._imu = (int(mujoco.mjtObj.mjOBJ_XBODY), self._base)  # the body frame, not its inertial frame
        cells = morph.cell_legs()
        self._legs = [(i, leg) for i, leg in enumerate(cells) if leg is not None]
        joint_slots, qadr, dadr = [], [], []
        self._leg_dofs = np.full((len(self._legs), 3), -1, dtype=np.int64)  # each leg's dofs, -1 padded
        for n, (i, leg) in enumerate(self._legs):
            if leg.foot is None:
                raise ValueError(f"leg {leg.name!r} names no foot body, which a MuJoCo source needs")
            for k, joint in enumerate(leg.joints):
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
                if jid < 0:
                    raise ValueError(f"leg {leg.name!r}: the model has no joint named {joint!r}")
                joint_slots.append(3 * i + k)
                qadr.append(model.jnt_qposadr[jid])
                dadr.append(model.jnt_dofadr[jid])
                self._leg_dofs[n, k] = model.jnt_dofadr[jid]
        self._joint_slots, self._qadr, self._dadr = (
            np.asarray(a, dtype=np.int64) for a in (joint_slots, qadr, dadr)
        )
        self._feet = np.array([_body_id(model, leg.foot, f"leg {leg.name!r} foot") for _, leg in self._legs])
        self._offsets = np.array([leg.foot_offset for _, leg in self._legs])
        self._foot_cells = np.array([i for i, _ in self._legs])
        self._leg_index = np.full(model.nbody, -1, dtype=np.int64)  # body -> leg whose foot link it is, or -1
        for n, foot in enumerate(self._feet):
            self._leg_index[self._foot_link(model, foot)] = n
        self._model = model
        self._six = np.zeros(6)
        self._force = np.zeros(6)
        self._tips = np.zeros((len(self._feet), 3))
        self._jac = np.zeros((len(self._feet), 3, model.nv))
        self._estimate = np.zeros((len(self._feet), 3))
        self.last_contacts: tuple[NDArray[np.float64], NDArray[np.bool_]] | None = None
        """The foot contacts found while reading the last sample with ``foot_force`` (see ``contacts``)."""
        self._buf = np.zeros(layout.size)
        self._blocks = [(s, self._buf[sl].reshape(-1, 3)) for s, sl in layout.slices().items()]
        slices = layout.slices()
        self._starts = np.array([slices[s].start if s in slices else -1 for s in _KINEMATIC], dtype=np.int64)
        self._real = ~np.concatenate([layout.padded(s).ravel() for s in layout.signals])

    def _foot_link(self, model: mujoco.MjModel, foot: int) -> list[int]:
        """The foot body and the bodies it is welded to, up to the first one that moves on a joint."""
        body, chain = foot, []
        while body not in (self._base, 0):
            chain.append(body)
            body = int(model.body_parentid[body])
        if body != self._base:
            raise ValueError(
                f"foot body {model.body(foot).name!r} is not below the base {model.body(self._base).name!r}"
            )
        link = [foot]
        while model.body_jntnum[link[-1]] == 0 and link[-1] != chain[-1]:
            link.append(int(model.body_parentid[link[-1]]))
        return link

    def read(self, data: mujoco.MjData, out: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fill ``out`` (the sample vector) from ``data``; padded scalars are left as they are."""
        m, d = self._model, data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        _legs_kernel(
            self._buf, self._starts, self._joint_slots, self._qadr, self._dadr, d.qpos, d.qvel,
            d.qfrc_actuator, d.xpos, d.xmat, d.cvel, d.subtree_com, self._base, self._root, self._feet,
            self._offsets, self._foot_cells, self._tips,
        )  # fmt: skip
        for signal, block in self._blocks:
            if signal == "foot_force":
                self.last_contacts = self.contacts(d)
                block[self._foot_cells] = self.last_contacts[0]
            elif signal == "foot_force_estimate":
                block[self._foot_cells] = self._force_estimate(d)
            elif signal == "base_ang_vel":
                mujoco.mj_objectVelocity(m, d, self._imu[0], self._imu[1], self._six, 1)
                block[0] = self._six[:3]
            elif signal == "base_lin_acc":
                mujoco.mj_rnePostConstraint(m, d)
                mujoco.mj_objectAcceleration(m, d, self._imu[0], self._imu[1], self._six, 1)
                block[0] = self._six[3:]
        out[self._real] = self._buf[self._real]
        return out

    def _force_estimate(self, d: mujoco.MjData) -> NDArray[np.float64]:
        """Per leg, the foot force estimated from the joint torques (see the class), newtons, base frame.

        Like ``contacts``' forces, the force on the foot from the world: the ground pushes a standing robot's
        feet up. Reads the kinematics and foot tips ``read`` has just computed.
        """
        m = self._model
        for n, foot in enumerate(self._feet):
            mujoco.mj_jac(m, d, self._jac[n], None, self._tips[n], foot)
        _force_estimate_kernel(
            self._estimate, self._jac, self._leg_dofs, d.qfrc_bias, d.qfrc_actuator, d.qfrc_passive,
            d.xmat[self._base], ESTIMATE_RCOND,
        )  # fmt: skip
        return self._estimate

    def contacts(self, d: mujoco.MjData) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Per leg, the force on the foot link from bodies that are not the robot's, and whether it touches.

        Forces are in newtons in the base frame; the contacts are those of the last physics step.
        """
        m = self._model
        forces = np.zeros((len(self._feet), 3))
        touching = np.zeros(len(self._feet), dtype=bool)
        if d.ncon:
            bodies = m.geom_bodyid[d.contact.geom]  # (ncon, 2)
            legs = self._leg_index[bodies]
            world = m.body_rootid[bodies] != self._root
            # a foot link's contact with the world; the force acts along the normal, from geom1 onto geom2
            for c, side in zip(*np.nonzero((legs >= 0) & world[:, ::-1]), strict=True):
                mujoco.mj_contactForce(m, d, c, self._force)
                force = d.contact.frame[c].reshape(3, 3).T @ self._force[:3]
                forces[legs[c, side]] += force if side == 1 else -force
                touching[legs[c, side]] = True
        return forces @ d.xmat[self._base].reshape(3, 3), touching


class ObservationSource:
    """Proprioception taken from named keys or indices of an environment's own observation.

    For environments without MuJoCo access (or whose observation already is what the robot senses).

    Args:
        layout: Signals and morphology (legs need only names and cells).
        spec: For every signal of the layout, ``(key, indices)``: ``key`` names an entry of a ``Dict``
            observation (``None`` for a flat ``Box`` observation) and ``indices`` has the signal's block shape
            (``(rows, cols, 3)`` for a leg signal, ``(3,)`` for a trunk signal), ``-1`` where padded.

    Example:
        >>> from pi_gym.morphology import Leg, Morphology
        >>> from pi_gym.signals import Layout
        >>> layout = Layout(("base_ang_vel",), Morphology("base", (Leg("L", (0, 0)),), grid=(1, 1)))
        >>> source = ObservationSource(layout, {"base_ang_vel": ("gyro", [0, 1, 2])})
        >>> source.read({"gyro": np.array([0.1, 0.2, 0.3])}, np.zeros(3))
        array([0.1, 0.2, 0.3])
    """

    def __init__(self, layout: Layout, spec: Mapping[str, tuple[str | None, ArrayLike]]) -> None:
        missing = [s for s in layout.signals if s not in spec]
        if missing:
            raise ValueError(f"the observation spec gives no (key, indices) for signals {missing}")
        self.layout = layout
        self._entries = []
        for signal, sl in layout.slices().items():
            key, index = spec[signal]
            shape = layout.shape(signal) if SIGNALS[signal].per_leg else (3,)
            index = np.asarray(index, dtype=np.int64)
            if index.shape != shape:
                raise ValueError(f"indices for {signal!r} must have shape {shape}, got {index.shape}")
            index = index.reshape(-1)
            slots = np.flatnonzero(index >= 0)
            self._entries.append((signal, key, sl, slots, index[slots]))

    def read(self, observation: Any, out: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fill ``out`` from one observation; padded scalars are left as they are."""
        for signal, key, sl, slots, index in self._entries:
            if key is None:
                if isinstance(observation, Mapping):
                    raise ValueError(
                        f"signal {signal!r} reads the whole observation, a Dict of {sorted(observation)}: "
                        "name its entry, as (key, indices)"
                    )
                values = observation
            else:
                if not isinstance(observation, Mapping) or key not in observation:
                    keys = (
                        sorted(observation)
                        if isinstance(observation, Mapping)
                        else type(observation).__name__
                    )
                    raise ValueError(
                        f"signal {signal!r} reads observation key {key!r}, but the observation has {keys}"
                    )
                values = observation[key]
            values = np.asarray(values, dtype=np.float64).reshape(-1)
            if index.size and index.max() >= values.size:
                raise ValueError(
                    f"signal {signal!r} reads index {int(index.max())} of {key or 'the observation'!r}, "
                    f"which has {values.size} values"
                )
            out[sl][slots] = values[index]
        return out


def build_source(
    env: gym.Env, signals: Sequence[str], morphology: Morphology | None, source: ObservationSpec | None
) -> tuple[Layout, MujocoSource | ObservationSource]:
    """Layout and source for an env: MuJoCo state where reachable, else an observation spec.

    An env that reports its own (noisy) sensors offers ``pi_source() -> (morphology, spec)``, which is used
    unless a source is given.

    Raises:
        ValueError: If neither the MuJoCo state nor a source is available, or an observation source comes
            without a morphology.
    """
    if source is None and hasattr(env.unwrapped, "pi_source"):
        own_morphology, source = env.unwrapped.pi_source()
        morphology = morphology or own_morphology
    state = mujoco_state(env)
    if source is None and state is None:
        name = env.spec.id if env.spec else type(env.unwrapped).__name__
        raise ValueError(
            f"{name} is not a legged robot that pi-gym can read: cannot reach the MuJoCo model and data of "
            f"{type(env.unwrapped).__name__} (no pi_gym.adapters entry fits); give source={{signal: "
            "(observation_key, indices)} to read the signals from its observation, together with "
            "morphology=Morphology(...)"
        )
    if morphology is None:
        if state is None:
            raise ValueError(
                "an observation source needs an explicit morphology=Morphology(...) (legs and grid)"
            )
        morphology = Morphology.from_mujoco(state[0])
    layout = Layout(check_signals(signals), morphology)
    if source is not None:
        return layout, ObservationSource(layout, source)
    return layout, MujocoSource(state[0], layout)


def passthrough_keys(env: gym.Env, passthrough: Sequence[str] | None) -> tuple[str, ...]:
    """The entries of ``env``'s ``Dict`` observation (or its whole other one) that PI observations carry on.

    ``None`` picks the default: for an env that reports its own sensors (``pi_source()``, as pi-gym's
    locomotion envs do), every entry its signals are not read from (``command``, ``last_action``); for any
    other env none. ``()`` passes nothing. An env whose observation is not a ``Dict`` (``Ant-v5``'s ``Box``)
    has one thing to pass, its whole observation, named :data:`OBSERVATION_KEY` (``("observation",)``).

    Example:
        >>> import pi_gym
        >>> passthrough_keys(gym.make("pi_gym/B2-v0"), None)
        ('command', 'last_action')
        >>> passthrough_keys(gym.make("Ant-v5"), ("observation",))
        ('observation',)

    Raises:
        ValueError: If a key is not an entry of the observation, or would clash with a PI key; or, of an
            observation that is not a ``Dict``, a name other than :data:`OBSERVATION_KEY`.
    """
    space = env.observation_space
    entries = space.spaces if isinstance(space, spaces.Dict) else {}
    if passthrough is None:
        if not hasattr(env.unwrapped, "pi_source"):
            return ()
        read = {key for key, _ in env.unwrapped.pi_source()[1].values()}
        return tuple(k for k in entries if k not in read)
    keys = (passthrough,) if isinstance(passthrough, str) else tuple(passthrough)
    if not isinstance(space, spaces.Dict):
        if keys in ((), (OBSERVATION_KEY,)):
            return keys
        raise ValueError(
            f"passthrough={list(keys)}: the observation is a {type(space).__name__}, not a Dict of "
            f"entries; pass it whole as ({OBSERVATION_KEY!r},)"
        )
    missing = [k for k in keys if k not in entries]
    if missing:
        raise ValueError(
            f"passthrough={list(keys)}: {missing} are not entries of the observation, which has "
            f"{list(entries)}"
        )
    clash = [k for k in keys if k in SIGNALS or k in (SAMPLE_KEY, "contact")]
    if clash:
        raise ValueError(
            f"passthrough keys {clash} clash with PI observation keys; pass them under other names"
        )
    return keys


class SampleReader:
    """Reads one sample vector per observation from an env, padded scalars at the midpoint of their bounds.

    A MuJoCo source reads a copy of the env's ``MjData`` (``mj_copyData``, about 8 µs for Ant-v5): reading
    recomputes kinematics, which would otherwise change what the env reads of its own data at the next step
    (Ant-v5's ``x_velocity`` and so its reward moved by up to 0.04).

    Args:
        env: The env (its MuJoCo data is read after every step where the source is a MuJoCo source).
        layout: Signals and morphology.
        source: Where the signals come from.
        bounds: Global bounds (only their midpoints are used, for padded scalars).
    """

    def __init__(
        self, env: gym.Env, layout: Layout, source: MujocoSource | ObservationSource, bounds: Bounds
    ) -> None:
        self.source = source
        self._adapter, self._unwrapped = find_adapter(env), env.unwrapped
        mids = np.concatenate([((lo + hi) / 2).ravel() for lo, hi in bounds.values.values()])
        self.pad = np.concatenate([layout.padded(s).ravel() for s in layout.signals])
        self.pad_values = mids[self.pad]
        self.size = layout.size
        self._copy: tuple[mujoco.MjModel, mujoco.MjData] | None = None

    def __call__(self, observation: Any) -> NDArray[np.float64]:
        """The sample of the env's current state (MuJoCo source) or of ``observation``."""
        out = np.empty(self.size)
        out[self.pad] = self.pad_values
        if isinstance(self.source, MujocoSource):
            model, data = self._adapter.handles(self._unwrapped)
            if self._copy is None or self._copy[0] is not model:
                self._copy = model, mujoco.MjData(model)
            mujoco.mj_copyData(self._copy[1], model, data)
            return self.source.read(self._copy[1], out)
        return self.source.read(observation, out)
