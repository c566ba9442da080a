"""Leg kinematics from a MuJoCo model: analytic 3-DoF inverse kinematics, one leg or batched, and the pose.

It reads an env only through :class:`LeggedEnv`, the public attributes of a
:class:`~pi_gym.envs.LocomotionEnv` that it and the reference gait use, so that neither this module nor
:mod:`~pi_gym.envs.gaits` imports :mod:`~pi_gym.envs.locomotion`: the env imports the reference gait (its
residual actions add to it), and the imports point one way, locomotion -> gaits -> kinematics.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..signals import Layout
    from .robots import Robot


class LeggedEnv(Protocol):
    """What the leg kinematics and the reference gait read of an env: a :class:`~pi_gym.envs.LocomotionEnv`.

    Example:
        >>> from pi_gym.envs import LocomotionEnv
        >>> legs, nominal, length = leg_kinematics(LocomotionEnv("go1"))  # a LocomotionEnv is a LeggedEnv
        >>> len(legs), nominal.shape, round(length, 3)
        (4, (4, 3), 0.426)
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    layout: Layout
    robot: Robot
    dt: float
    action_scale: float
    standing_qpos: NDArray[np.float64]
    standing_q: NDArray[np.float64]
    base_body: int
    foot_bodies: list[int]

    @property
    def command(self) -> NDArray[np.float64]:
        """The commanded base velocity (vx, vy, yaw rate)."""
        ...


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


def com_offset(env: LeggedEnv) -> NDArray[np.float64]:
    """The robot's centre of mass relative to the base origin in the standing pose, base frame."""
    data = mujoco.MjData(env.model)
    data.qpos[:] = env.standing_qpos
    mujoco.mj_kinematics(env.model, data)
    mujoco.mj_comPos(env.model, data)
    rot = data.xmat[env.base_body].reshape(3, 3)
    return rot.T @ (data.subtree_com[env.base_body] - data.xpos[env.base_body])


def leg_kinematics(env: LeggedEnv) -> tuple[list[LegIK], NDArray[np.float64], float]:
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
