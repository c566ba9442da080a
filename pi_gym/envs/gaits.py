"""Reference gaits: trot and crawl controllers that walk the locomotion robots at commanded velocities.

A phase clock runs each leg through stance (the foot moves backward under the body at the commanded
velocity) and swing (the foot lifts and flies to a Raibert touchdown point). Foot targets, in the base frame,
become joint targets through analytic 3-DoF inverse kinematics built from the model's own link geometry, and
the environment's joint PD tracks them. The controller reads the true base velocity (it is a data generator,
not an estimator).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .locomotion import LocomotionEnv


@dataclass(frozen=True)
class Gait:
    """Timing of a gait: duty factor and per-leg phase offsets (legs LF, RF, LH, RH)."""

    name: str
    duty: float
    offsets: tuple[float, float, float, float]
    frequency: float
    """Cycle frequency in Hz for a leg 0.43 m long (go1); scaled by sqrt(0.43 / leg length)."""
    sway: float = 0.0
    """Body sway away from the swinging leg, as a fraction of the leg length (static balance of a crawl)."""


GAITS = {
    g.name: g
    for g in (
        Gait("trot", duty=0.5, offsets=(0.0, 0.5, 0.5, 0.0), frequency=2.5),  # diagonal pairs together
        Gait("crawl", duty=0.75, offsets=(0.25, 0.75, 0.0, 0.5), frequency=1.2, sway=0.1),  # LH LF RH RF
    )
}
"""Gaits by name."""


def get_gait(name: str) -> Gait:
    """The gait of that name; an unknown name lists the valid ones."""
    if name not in GAITS:
        raise ValueError(f"unknown gait {name!r}; choose from {list(GAITS)}")
    return GAITS[name]


def _rot_y(a: float, v: NDArray) -> NDArray:
    """MuJoCo's rotation about +y by ``a`` applied to an (x, z) vector."""
    c, s = np.cos(a), np.sin(a)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])


class LegIK:
    """Analytic inverse kinematics of one 3-DoF leg: HAA about x, then HFE and KFE about y.

    Built from the model: the joint anchors, the link offsets between them, the axis signs. Targets are foot
    points in the base frame; the knee keeps the bending direction of the standing pose.
    """

    def __init__(self, model: mujoco.MjModel, joints: tuple[str, ...], foot: int, stand: NDArray) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
        bodies = [int(model.jnt_bodyid[j]) for j in ids]
        chain = [*bodies, foot]
        for b in chain:
            if not np.allclose(model.body_quat[b], [1, 0, 0, 0]) or np.any(model.jnt_pos[ids] != 0):
                raise ValueError(
                    "analytic IK needs axis-aligned links at the joint origins; "
                    f"body {model.body(b).name!r} is not"
                )
        axes = model.jnt_axis[ids]
        if not (np.allclose(np.abs(axes), [[1, 0, 0], [0, 1, 0], [0, 1, 0]])):
            raise ValueError(f"analytic IK needs HAA about x and HFE, KFE about y, got axes {axes.tolist()}")
        self.signs = axes[[0, 1, 2], [0, 1, 1]]
        self.qadr = model.jnt_qposadr[ids]
        self.hip = model.body_pos[bodies[0]].copy()  # HAA anchor in the base frame (the base is the parent)
        self.t = model.body_pos[bodies[1]].copy()
        c, f = model.body_pos[bodies[2]], model.body_pos[foot]
        self.c, self.f = c[[0, 2]], f[[0, 2]]
        self.offset_y = self.t[1] + c[1] + f[1]
        bend = self.signs[2] * stand[2] - np.arctan2(
            self.c[0] * self.f[1] - self.c[1] * self.f[0], self.c @ self.f
        )
        self.knee_sign = 1.0 if np.sin(bend) >= 0 else -1.0

    def forward(self, q: NDArray) -> NDArray:
        """Foot point in the base frame for joint angles ``q`` (HAA, HFE, KFE)."""
        a1, a2, a3 = self.signs * q
        w = _rot_y(a2, self.c + _rot_y(a3, self.f))
        local = np.array([self.t[0] + w[0], self.offset_y, self.t[2] + w[1]])
        c1, s1 = np.cos(a1), np.sin(a1)
        return self.hip + np.array([local[0], c1 * local[1] - s1 * local[2], s1 * local[1] + c1 * local[2]])

    def inverse(self, p: NDArray) -> NDArray:
        """Joint angles (HAA, HFE, KFE) that put the foot at ``p`` (base frame); unreachable points clamp."""
        y, z = (p - self.hip)[1:]
        lateral = self.offset_y
        down = -np.sqrt(max(y * y + z * z - lateral * lateral, 1e-9))
        a1 = np.arctan2(z, y) - np.arctan2(down, lateral)
        c1, s1 = np.cos(a1), np.sin(a1)
        rel = p - self.hip
        x_l, z_l = rel[0] - self.t[0], -s1 * rel[1] + c1 * rel[2] - self.t[2]
        w = np.array([x_l, z_l])
        c, f = self.c, self.f
        k = (w @ w - c @ c - f @ f) / 2
        a, b = c @ f, c[0] * f[1] - c[1] * f[0]
        ratio = np.clip(k / np.hypot(a, b), -1.0, 1.0)
        a3 = np.arctan2(b, a) + self.knee_sign * np.arccos(ratio)
        g = c + _rot_y(a3, f)
        a2 = np.arctan2(g[1], g[0]) - np.arctan2(w[1], w[0])
        return np.array([a1, a2, a3]) * self.signs


class LegsIK:
    """The inverse kinematics of several legs at once: :meth:`LegIK.inverse` of each, batched in NumPy.

    Example:
        >>> from pi_gym.envs import LocomotionEnv
        >>> legs, nominal, _ = leg_kinematics(LocomotionEnv("go1"))
        >>> batched = LegsIK(legs)
        >>> bool(np.allclose(batched.inverse(nominal), [leg.inverse(p) for leg, p in zip(legs, nominal)]))
        True
    """

    def __init__(self, legs: Sequence[LegIK]) -> None:
        self.signs = np.array([leg.signs for leg in legs])
        self.hip, self.t = np.array([leg.hip for leg in legs]), np.array([leg.t for leg in legs])
        self.c, self.f = np.array([leg.c for leg in legs]), np.array([leg.f for leg in legs])
        self.lateral = np.array([leg.offset_y for leg in legs])
        self.knee_sign = np.array([leg.knee_sign for leg in legs])
        c, f = self.c, self.f
        self.k0 = (np.sum(c * c, axis=1) + np.sum(f * f, axis=1)) / 2
        a, b = np.sum(c * f, axis=1), c[:, 0] * f[:, 1] - c[:, 1] * f[:, 0]
        self.norm, self.knee_offset = np.hypot(a, b), np.arctan2(b, a)

    def inverse(self, points: NDArray) -> NDArray:
        """Joint angles ``(legs, 3)`` that put each foot at its point ``(legs, 3)`` (base frame)."""
        rel = points - self.hip
        y, z = rel[:, 1], rel[:, 2]
        down = -np.sqrt(np.maximum(y * y + z * z - self.lateral**2, 1e-9))
        a1 = np.arctan2(z, y) - np.arctan2(down, self.lateral)
        c1, s1 = np.cos(a1), np.sin(a1)
        w0, w1 = rel[:, 0] - self.t[:, 0], -s1 * y + c1 * z - self.t[:, 2]
        ratio = np.clip((w0 * w0 + w1 * w1 - 2 * self.k0) / 2 / self.norm, -1.0, 1.0)
        a3 = self.knee_offset + self.knee_sign * np.arccos(ratio)
        c3, s3 = np.cos(a3), np.sin(a3)
        f, c = self.f, self.c
        g0, g1 = c[:, 0] + c3 * f[:, 0] + s3 * f[:, 1], c[:, 1] - s3 * f[:, 0] + c3 * f[:, 1]
        a2 = np.arctan2(g1, g0) - np.arctan2(w1, w0)
        return np.stack([a1, a2, a3], axis=1) * self.signs


def com_offset(env: LocomotionEnv) -> NDArray[np.float64]:
    """The robot's centre of mass relative to the base origin in the standing pose, base frame."""
    data = mujoco.MjData(env.model)
    data.qpos[:] = env.standing_qpos
    mujoco.mj_kinematics(env.model, data)
    mujoco.mj_comPos(env.model, data)
    rot = data.xmat[env.base_body].reshape(3, 3)
    return rot.T @ (data.subtree_com[env.base_body] - data.xpos[env.base_body])


def leg_kinematics(env: LocomotionEnv) -> tuple[list[LegIK], NDArray[np.float64], float]:
    """Each leg's IK, the nominal foot points (legs, 3) in the base frame, and the leg length (m).

    The nominal points are the standing pose's feet, shifted forward so that they centre under the centre of
    mass.
    """
    model, legs = env.model, env.layout.morphology.legs
    stand = env.standing_q.reshape(len(legs), 3)
    iks = [LegIK(model, leg.joints, env.foot_bodies[i], stand[i]) for i, leg in enumerate(legs)]
    nominal = np.array([ik.forward(stand[i]) for i, ik in enumerate(iks)])
    nominal[:, 0] += com_offset(env)[0] - nominal[:, 0].mean()
    return iks, nominal, float(np.linalg.norm(iks[0].c) + np.linalg.norm(iks[0].f))


def stride_frequency(
    gait: Gait, base: float, command: NDArray[np.float64], nominal: NDArray[np.float64], max_stride: NDArray
) -> float:
    """The gait frequency (Hz): ``base``, raised where the commanded stride would pass ``max_stride`` (x, y).

    The stride of a foot is its sweep during a stance: the commanded velocity plus the yaw rate times the
    foot's lever arm (``nominal`` foot points, base frame).
    """
    sweep = np.abs(command[:2]) + abs(command[2]) * np.abs(nominal[:, 1::-1]).max(axis=0)
    return max(base, float(np.max(gait.duty * sweep / max_stride)))


class GaitController:
    """Trot or crawl for a :class:`LocomotionEnv`, following its command.

    Args:
        env: The environment (its model gives the legs' geometry and the standing pose).
        gait: ``"trot"`` or ``"crawl"``.
        step_height: Swing height, metres (default 22 % of the leg length).
        raibert_gain: Touchdown correction per m/s of velocity error, seconds.

    Example:
        >>> from pi_gym.envs import LocomotionEnv
        >>> env = LocomotionEnv("go1", command=(0.5, 0.0, 0.0))
        >>> obs, info = env.reset(seed=0)
        >>> controller = GaitController(env, "trot")
        >>> obs, reward, terminated, truncated, info = env.step(controller.action())
        >>> terminated
        False
    """

    env_kwargs: ClassVar[dict[str, Any]] = {"action_scale": 1.0}
    """The env arguments it walks best with (joint targets up to 1 rad from the standing pose)."""

    def __init__(
        self,
        env: LocomotionEnv,
        gait: str = "trot",
        step_height: float | None = None,
        raibert_gain: float = 0.03,
    ) -> None:
        self.settings = {"controller": "reference", "gait": gait, "step_height": step_height,
                         "raibert_gain": raibert_gain}  # fmt: skip
        """The controller's arguments, JSON-ready (for the records of the data it generates)."""
        self.env, self.gait = env, get_gait(gait)
        self.legs, self.nominal, self.length = leg_kinematics(env)
        self.batched = LegsIK(self.legs)
        length = self.length
        self.frequency = self.gait.frequency * np.sqrt(0.43 / length)
        self.max_stride = np.array([0.6, 0.25]) * length  # forward and lateral stride limits
        self.step_height = 0.22 * length if step_height is None else step_height
        self.raibert_gain = raibert_gain
        self.ramp_time = 1.0
        self.phase = self.time = 0.0

    def reset(self) -> None:
        """Restart the gait clock (at an episode's start): the next step ramps up from standing again."""
        self.phase = self.time = 0.0

    def foot_targets(self) -> NDArray[np.float64]:
        """Foot points (legs, 3) in the base frame for the current phase, and advance the phase."""
        env, gait = self.env, self.gait
        d = env.data
        rot = d.xmat[env.base_body].reshape(3, 3)
        velocity = (rot.T @ d.qvel[:3])[:2]
        self.time += env.dt
        command = env.command * min(1.0, self.time / self.ramp_time)  # start from standing smoothly
        frequency = stride_frequency(gait, self.frequency, command, self.nominal, self.max_stride)
        stance_time = gait.duty / frequency
        self.phase = (self.phase + env.dt * frequency) % 1.0
        home = self.nominal
        phase = (self.phase + np.asarray(gait.offsets)) % 1.0
        yaw_shift = (
            home[:, 1::-1] * np.array([-1.0, 1.0]) * command[2]
        )  # velocity of the foot point under a yaw rate
        shift = (command[:2] + yaw_shift) * stance_time
        stance = (phase < gait.duty)[:, None]
        s = np.where(stance[:, 0], phase / gait.duty, (phase - gait.duty) / (1 - gait.duty))
        # stance: slide back under the body; swing: lift and fly to the Raibert touchdown point
        start = home[:, :2] - 0.5 * shift
        land = home[:, :2] + 0.5 * shift + self.raibert_gain * (velocity - command[:2])
        blend = (s - np.sin(2 * np.pi * s) / (2 * np.pi))[:, None]
        targets = home.copy()
        targets[:, :2] = np.where(
            stance, home[:, :2] + (0.5 - s)[:, None] * shift, start + blend * (land - start)
        )
        targets[:, 2] += np.where(stance[:, 0], 0.0, self.step_height * np.sin(np.pi * s))
        targets[:, :2] += self._sway()
        return targets

    def _sway(self) -> NDArray[np.float64]:
        """Shift of every foot toward the leg that swings: the body leans away from it, over the other three.

        Each leg pulls with a raised-cosine window centred on its swing and twice as long, so the body is
        over the support triangle when the foot lifts.
        """
        gait = self.gait
        if gait.sway == 0:
            return np.zeros(2)
        swing = 1 - gait.duty
        shift = np.zeros(2)
        for i, offset in enumerate(gait.offsets):
            centre = gait.duty + swing / 2
            distance = ((self.phase + offset) % 1.0 - centre + 0.5) % 1.0 - 0.5  # in cycles, wrapped
            weight = 0.5 * (1 + np.cos(np.pi * distance / swing)) if abs(distance) < swing else 0.0
            direction = self.nominal[i, :2] / np.linalg.norm(self.nominal[i, :2])
            shift += weight * direction
        return gait.sway * self.env.robot.sway_gain * self.length * shift

    def joint_targets(self) -> NDArray[np.float64]:
        """Joint angle targets (actuator order, radians) for this control step; advances the phase."""
        targets = self.foot_targets()
        return self.batched.inverse(targets).ravel()

    def action(self) -> NDArray[np.float32]:
        """The env action (normalised joint targets) for this control step."""
        q = self.joint_targets()
        return np.clip((q - self.env.standing_q) / self.env.action_scale, -1.0, 1.0).astype(np.float32)
