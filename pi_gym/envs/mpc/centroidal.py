"""Convex model-predictive control of ground reaction forces on a single rigid body (MIT Cheetah style).

The robot is one rigid body with the model's mass and composite inertia. Its state ``x`` (13) is roll, pitch,
yaw, centre-of-mass position, angular velocity (world), linear velocity (world) and gravity; linearised about
the current yaw, its dynamics are linear in the feet's forces, so the horizon's states are an affine function
of the forces of the legs in contact (the condensed formulation) and the tracking problem is a small dense QP
in the forces alone, with the friction pyramid and normal-force bounds as constraints.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray
from threadpoolctl import ThreadpoolController

from .solvers import get_solver

WEIGHTS = (10.0, 10.0, 10.0, 20.0, 20.0, 50.0, 1.0, 1.0, 0.5, 4.0, 4.0, 2.0)
"""State weights of the tracking cost: roll, pitch, yaw, x, y, z, angular and linear velocity (world)."""


def rigid_body(model: mujoco.MjModel, qpos: NDArray[np.float64], base: int) -> tuple[float, NDArray]:
    """Mass and composite inertia about the centre of mass, in the base frame, of the robot at ``qpos``.

    Example:
        >>> from pi_gym.envs import LocomotionEnv
        >>> env = LocomotionEnv("go1")
        >>> mass, inertia = rigid_body(env.model, env.standing_qpos, env.base_body)
        >>> round(mass, 2), bool(np.all(np.linalg.eigvalsh(inertia) > 0))
        (12.74, True)
    """
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    bodies = [b for b in range(model.nbody) if _descends(model, b, base)]
    mass = float(model.body_subtreemass[base])
    com = data.subtree_com[base]
    inertia = np.zeros((3, 3))
    for b in bodies:
        rot = data.ximat[b].reshape(3, 3)
        r = data.xipos[b] - com
        inertia += rot @ np.diag(model.body_inertia[b]) @ rot.T
        inertia += model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    base_rot = data.xmat[base].reshape(3, 3)
    return mass, base_rot.T @ inertia @ base_rot


def _descends(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body not in (root, 0):
        body = int(model.body_parentid[body])
    return body == root


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(..., 3, 3)`` cross-product matrices of ``(..., 3)`` vectors."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


class CentroidalMPC:
    """The force QP over a horizon: track a reference state trajectory with the legs in contact.

    Args:
        mass: Robot mass (kg).
        inertia: Composite inertia about the centre of mass, base frame ``(3, 3)``.
        horizon: Steps of the horizon.
        dt: Seconds per step.
        mu: The controller's friction coefficient (the pyramid ``|f_x|, |f_y| <= mu f_z``): its own
            assumption, never the ground's true friction.
        force_range: Bounds of each foot's normal force (N).
        weights: State weights (12, see :data:`WEIGHTS`).
        force_weight: Weight of the squared forces, per (m g)^2.
        tangential_weight: Multiplier of ``force_weight`` for the tangential (x, y) forces: above 1, the MPC
            prefers pushing down to pushing sideways, which a foot does not slip under.
        solver: A QP back-end of :data:`~pi_gym.envs.mpc.solvers.SOLVERS`.
        iteration_limit: The solver's iteration limit.

    Attributes:
        solve_times: Seconds of each QP solve (building the QP included).
        failures: How many solves failed (and fell back to the static force split).

    Example:
        >>> mpc = CentroidalMPC(10.0, np.diag([0.1, 0.2, 0.2]), horizon=10, dt=0.03, mu=0.5,
        ...                     force_range=(0.0, 200.0))
        >>> x0 = np.r_[np.zeros(5), 0.3, np.zeros(6), 9.81]
        >>> feet = np.tile([[0.2, 0.15, -0.3], [0.2, -0.15, -0.3], [-0.2, 0.15, -0.3], [-0.2, -0.15, -0.3]],
        ...                (10, 1, 1))
        >>> forces, ok = mpc.solve(x0, np.tile(x0, (10, 1)), feet, np.ones((10, 4), bool))
        >>> ok, round(float(forces[:, 2].sum()), 0)
        (True, 98.0)
    """

    def __init__(
        self,
        mass: float,
        inertia: NDArray[np.float64],
        horizon: int,
        dt: float,
        mu: float,
        force_range: tuple[float, float],
        weights: Sequence[float] = WEIGHTS,
        force_weight: float = 1e-2,
        tangential_weight: float = 1.0,
        solver: str = "daqp",
        iteration_limit: int = 1000,
    ) -> None:
        if not mu > 0:
            raise ValueError(f"mu must be > 0, got {mu!r}")
        if not 0 <= force_range[0] < force_range[1]:
            raise ValueError(f"force_range must be (low, high) with 0 <= low < high, got {force_range!r}")
        if len(weights) != 12:
            raise ValueError(f"weights needs 12 state weights, got {len(weights)}")
        self.mass, self.inertia_inv = float(mass), np.linalg.inv(inertia)
        self.horizon, self.dt = int(horizon), float(dt)
        self.force_range = (float(force_range[0]), float(force_range[1]))
        self.weights = np.tile(np.r_[weights, 0.0], self.horizon)
        per_force = (
            np.array([tangential_weight, tangential_weight, 1.0]) * force_weight / (self.mass * 9.81) ** 2
        )
        self._force_weights = np.tile(per_force, 4 * self.horizon)
        self.solver, self._solve, self.iteration_limit = solver, get_solver(solver), iteration_limit
        self.solve_times: list[float] = []
        self.failures = 0
        self._previous = np.zeros(12 * self.horizon)
        self._blas = ThreadpoolController()
        # per force: f_x -+ mu f_z, f_y -+ mu f_z (the pyramid's mu written by the mu setter), f_z
        rows = np.array(
            [[1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [0.0, 1.0, -1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]
        )
        forces = 4 * self.horizon
        self._constraint = np.kron(np.eye(forces), rows)
        mu_terms = np.zeros((5, 3))
        mu_terms[:4, 2] = 1.0
        self._mu_entries = np.kron(np.eye(forces), mu_terms) != 0
        self._mu_signs = self._constraint[self._mu_entries]
        self.mu = mu
        self._lower = np.tile([-np.inf, 0.0, -np.inf, 0.0, self.force_range[0]], forces)
        self._upper = np.tile([0.0, np.inf, 0.0, np.inf, self.force_range[1]], forces)

    @property
    def mu(self) -> float:
        """The friction coefficient of the pyramid (settable: a controller may adapt its estimate)."""
        return self._mu

    @mu.setter
    def mu(self, value: float) -> None:
        self._mu = float(value)
        self._constraint[self._mu_entries] = self._mu_signs * self._mu

    def dynamics(self, yaw: float, feet: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Discrete ``A`` (13, 13) and ``B`` per step ``(horizon, 13, 12)`` for feet ``(horizon, 4, 3)``.

        Exact for forces held over each step (the continuous ``A`` is nilpotent: ``A^3 = 0``).
        """
        c, s = np.cos(yaw), np.sin(yaw)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        a = np.zeros((13, 13))
        a[0:3, 6:9] = rz.T
        a[3:6, 9:12] = np.eye(3)
        a[11, 12] = -1.0
        dt = self.dt
        ad = np.eye(13) + a * dt + a @ a * (dt * dt / 2)
        inertia_inv = rz @ self.inertia_inv @ rz.T
        b = np.zeros((len(feet), 13, 12))
        b[:, 6:9] = (inertia_inv @ _skew(feet)).transpose(0, 2, 1, 3).reshape(len(feet), 3, 12)
        b[:, 9:12] = np.tile(np.eye(3) / self.mass, 4)
        bd = (np.eye(13) * dt + a * (dt * dt / 2)) @ b
        return ad, bd

    def solve(
        self,
        x0: NDArray[np.float64],
        reference: NDArray[np.float64],
        feet: NDArray[np.float64],
        contact: NDArray[np.bool_],
    ) -> tuple[NDArray[np.float64], bool]:
        """Forces ``(4, 3)`` (world) of the horizon's first step, and whether the QP was solved.

        Args:
            x0: The current state (13).
            reference: Reference states of steps 1..horizon ``(horizon, 13)``.
            feet: Each foot's position relative to the centre of mass at each step ``(horizon, 4, 3)``.
            contact: Which legs are in stance at each step ``(horizon, 4)``.

        On a failed solve the weight is split evenly among the legs in contact now (vertical forces), the
        failure counted in :attr:`failures`.
        """
        start = time.perf_counter()
        with self._blas.limit(limits=1, user_api="blas"):  # threads only slow matrices this small down
            forces, solved = self._forces(x0, reference, feet, contact)
        self.solve_times.append(time.perf_counter() - start)
        return forces, solved

    def _forces(self, x0, reference, feet, contact) -> tuple[NDArray[np.float64], bool]:
        n = self.horizon
        ad, bd = self.dynamics(float(x0[2]), feet)
        powers = np.empty((n, 13, 13))
        powers[0] = np.eye(13)
        for k in range(1, n):
            powers[k] = ad @ powers[k - 1]
        free = (ad @ powers @ x0).ravel()  # A^(k+1) x0
        effect = powers[:, None] @ bd[None]  # A^m B_j
        k, j = np.tril_indices(n)
        blocks = np.zeros((n, n, 13, 12))
        blocks[k, j] = effect[k - j, j]
        columns = np.repeat(contact.ravel(), 3)
        bqp = blocks.transpose(0, 2, 1, 3).reshape(13 * n, 12 * n)[:, columns]
        weighted = bqp * self.weights[:, None]
        hessian = bqp.T @ weighted + np.diag(self._force_weights[columns])
        gradient = weighted.T @ (free - reference.ravel())
        count = int(contact.sum())
        constraint = self._constraint[: 5 * count, : 3 * count]  # block diagonal: one pyramid per force
        lower, upper = self._lower[: 5 * count], self._upper[: 5 * count]
        warm = np.r_[self._previous[12:], self._previous[-12:]][columns]
        x = None
        if np.all(np.isfinite(hessian)) and np.all(np.isfinite(gradient)):
            x = self._solve(hessian, gradient, constraint, lower, upper, warm, self.iteration_limit)
        solved = x is not None and bool(np.all(np.isfinite(x)))
        full = np.zeros(12 * n)
        if solved:
            full[columns] = x
        else:
            self.failures += 1
            full[:12] = self.fallback(contact[0]).ravel()
        self._previous = full
        return full[:12].reshape(4, 3), solved

    @property
    def plan(self) -> NDArray[np.float64]:
        """The forces ``(horizon, 4, 3)`` of the last solve over its horizon (zero for legs in swing)."""
        return self._previous.reshape(self.horizon, 4, 3).copy()

    def fallback(self, contact: NDArray[np.bool_]) -> NDArray[np.float64]:
        """The safe forces ``(4, 3)``: the weight split evenly among the legs in ``contact``, vertical."""
        forces = np.zeros((4, 3))
        if contact.any():
            forces[contact, 2] = np.clip(self.mass * 9.81 / contact.sum(), *self.force_range)
        return forces

    def reset(self) -> None:
        """Forget the warm start (at an episode's start)."""
        self._previous[:] = 0.0
