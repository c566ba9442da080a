"""The legs of a robot, where they sit in the PI grid, and their discovery from a MuJoCo model."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

ROW_NAMES = {1: ("",), 2: ("F", "H"), 3: ("F", "M", "H")}
"""Leg-name suffixes by number of grid rows: a quadruped's legs are LF RF / LH RH, a hexapod's add LM RM."""

HOW_TO_OVERRIDE = (
    "Give the morphology explicitly, e.g. Morphology(base='torso', legs=(Leg('LF', cell=(0, 0), "
    "joints=('hip', 'thigh', 'knee'), foot='lf_foot'), ...), grid=(2, 2)), and pass it as morphology=..."
)


@dataclass(frozen=True)
class Leg:
    """One leg: its name, its cell in the PI grid, and (for MuJoCo sources) its joints and foot.

    Args:
        name: Leg name used in signal names, e.g. ``"LF"``.
        cell: ``(row, col)`` in the grid; rows run front to back, columns left to right.
        joints: Up to three hinge joints, hip to foot (HAA, HFE, KFE). Fewer are padded with a constant
            channel; more than three is an error (pick the three that matter).
        foot: The body that carries the foot: its name, or its id where the name is empty or shared.
        foot_offset: The foot point in that body's frame (the contact tip), metres.
    """

    name: str
    cell: tuple[int, int]
    joints: tuple[str, ...] = ()
    foot: str | int | None = None
    foot_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if len(self.joints) > 3:
            raise ValueError(
                f"leg {self.name!r} has {len(self.joints)} joints {self.joints}; a triplet takes at most 3"
            )
        object.__setattr__(self, "cell", (int(self.cell[0]), int(self.cell[1])))
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "foot_offset", tuple(float(v) for v in self.foot_offset))


@dataclass(frozen=True)
class Morphology:
    """A legged robot as the PI sees it: a base body and legs placed on a ``rows x cols`` grid.

    Args:
        base: Name of the floating base (trunk) body.
        legs: The legs, each with a distinct grid cell.
        grid: ``(rows, cols)``; cells without a leg hold constant channels.
        imu_site: Optional site on the base where the IMU sits; the base origin otherwise.

    Example:
        >>> m = Morphology("trunk", (Leg("L", (0, 0)), Leg("R", (0, 1))), grid=(1, 2))
        >>> [leg.name for leg in m.legs], m.grid
        (['L', 'R'], (1, 2))
    """

    base: str
    legs: tuple[Leg, ...]
    grid: tuple[int, int]
    imu_site: str | None = field(default=None)

    def __post_init__(self) -> None:
        rows, cols = self.grid
        object.__setattr__(self, "grid", (int(rows), int(cols)))
        object.__setattr__(self, "legs", tuple(self.legs))
        if not self.legs:
            raise ValueError("a morphology needs at least one leg")
        cells = [leg.cell for leg in self.legs]
        if len(set(cells)) != len(cells):
            raise ValueError(f"two legs share a grid cell: {cells}")
        for leg in self.legs:
            if not (0 <= leg.cell[0] < rows and 0 <= leg.cell[1] < cols):
                raise ValueError(
                    f"leg {leg.name!r} sits at cell {leg.cell}, outside the {rows} x {cols} grid"
                )
        names = [leg.name for leg in self.legs]
        if len(set(names)) != len(names):
            raise ValueError(f"leg names must be unique, got {names}")

    @property
    def placement(self) -> tuple[tuple[int, int], tuple[tuple[str, tuple[int, int]], ...]]:
        """What the images depend on: the grid and every leg's ``(name, cell)``.

        Two morphologies with equal placements tile their PIs alike, so a contact head trained on one takes
        the PIs of the other; ``==`` compares everything (base, joints, feet), e.g. the sub-environments of
        one batch.
        """
        return self.grid, tuple((leg.name, leg.cell) for leg in self.legs)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary; :meth:`from_dict` inverts it.

        Example:
            >>> m = Morphology("trunk", (Leg("L", (0, 0), ("hip",)), Leg("R", (0, 1))), grid=(1, 2))
            >>> Morphology.from_dict(m.to_dict()) == m
            True
        """
        return {
            "base": self.base,
            "grid": list(self.grid),
            "legs": [
                {
                    "name": leg.name,
                    "cell": list(leg.cell),
                    "joints": list(leg.joints),
                    "foot": leg.foot,
                    "foot_offset": list(leg.foot_offset),
                }
                for leg in self.legs
            ],
            "imu_site": self.imu_site,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Morphology:
        """Inverse of :meth:`to_dict`.

        A leg may also be the pair ``[name, [row, col]]`` and ``base`` may be missing (``"base"``): the
        placement-only form that contact-head cards and dataset shards hold.

        Raises:
            ValueError: If ``data`` lacks ``grid`` or ``legs``, or a leg is neither form.
        """
        if not isinstance(data, Mapping) or "grid" not in data or "legs" not in data:
            raise ValueError(
                f"expected a morphology dictionary with 'grid' and 'legs' entries, got {data!r:.200}"
            )
        legs = []
        for entry in data["legs"]:
            if isinstance(entry, Mapping):
                legs.append(Leg(**entry))
            elif isinstance(entry, list | tuple) and len(entry) == 2:
                legs.append(Leg(str(entry[0]), tuple(entry[1])))
            else:
                raise ValueError(
                    f"a leg is {{'name', 'cell', 'joints', 'foot', 'foot_offset'}} or [name, [row, col]], "
                    f"got {entry!r}"
                )
        return cls(str(data.get("base", "base")), tuple(legs), tuple(data["grid"]), data.get("imu_site"))

    def cell_legs(self) -> list[Leg | None]:
        """The leg of every grid cell, row by row (``None`` for an empty cell)."""
        by_cell = {leg.cell: leg for leg in self.legs}
        return [by_cell.get((r, c)) for r in range(self.grid[0]) for c in range(self.grid[1])]

    @classmethod
    def from_mujoco(cls, model: mujoco.MjModel, base: str | None = None) -> Morphology:
        """Discover the legs of any MuJoCo model with a floating base.

        The base is the body with a free joint (or ``base``). Every chain from a child body of the base to
        a leaf body that has at least one hinge joint is a leg; its first three hinges, from the base out,
        form its triplet. The foot is the leaf body, its tip the far end of the leaf's capsule (if it has
        one). Legs go into the grid by where their feet are in the base frame at the model's reference pose
        ``qpos0`` (x forward, y left): left and right columns, rows front to back.

        Raises:
            ValueError: If the model has no floating base or no leg, or the legs cannot be split evenly into
                a left and a right column; the message says how to give the morphology explicitly.
        """
        base_id = _find_base(model, base)
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        chains = [chain for chain in _leaf_chains(model, base_id) if _hinges(model, chain)]
        if not chains:
            raise ValueError(
                f"body {model.body(base_id).name!r} has no leg (no chain with a hinge). {HOW_TO_OVERRIDE}"
            )
        rot, origin = data.xmat[base_id].reshape(3, 3), data.xpos[base_id]
        feet, offsets = [], []
        for chain in chains:
            offset = _foot_offset(model, chain[-1])
            tip = data.xpos[chain[-1]] + data.xmat[chain[-1]].reshape(3, 3) @ offset
            feet.append(rot.T @ (tip - origin))
            offsets.append(offset)
        cells, grid = _grid_cells(np.asarray(feet), [model.body(c[-1]).name for c in chains])
        rows = ROW_NAMES.get(grid[0])
        legs = []
        for chain, cell, offset in zip(chains, cells, offsets, strict=True):
            side = "LR"[cell[1]]
            name = f"{side}{rows[cell[0]]}" if rows else f"{side}{cell[0]}"
            joints = tuple(model.joint(j).name for j in _hinges(model, chain)[:3])
            legs.append(Leg(name, cell, joints, _body_ref(model, chain[-1]), tuple(offset)))
        legs.sort(key=lambda leg: leg.cell)
        return cls(model.body(base_id).name, tuple(legs), grid, _imu_site(model, base_id))


def _find_base(model: mujoco.MjModel, base: str | None) -> int:
    if base is not None:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base)
        if body < 0:
            raise ValueError(f"no body named {base!r} in the model")
        return body
    free = [
        int(model.jnt_bodyid[j])
        for j in range(model.njnt)
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)
    ]
    if not free:
        raise ValueError(
            f"the model has no floating base (no free joint), so it is not a legged robot. {HOW_TO_OVERRIDE}"
        )
    if len(free) > 1:
        names = [model.body(b).name for b in free]
        raise ValueError(
            f"the model has several free bodies {names}; pass base=... to pick the robot's trunk"
        )
    return free[0]


def _leaf_chains(model: mujoco.MjModel, base: int) -> list[list[int]]:
    """Body chains from each child of ``base`` down to each leaf below it."""
    children: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[b]), []).append(b)
    chains, stack = [], [[c] for c in children.get(base, [])]
    while stack:
        chain = stack.pop(0)
        below = children.get(chain[-1], [])
        if below:
            stack[:0] = [[*chain, c] for c in below]
        else:
            chains.append(chain)
    return chains


def _hinges(model: mujoco.MjModel, chain: list[int]) -> list[int]:
    return [
        j
        for body in chain
        for j in range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
    ]


def _foot_offset(model: mujoco.MjModel, body: int) -> NDArray[np.float64]:
    """The contact tip in the foot body's frame: the far end of its capsule, else the body origin."""
    best, best_dist = np.zeros(3), 0.0
    for g in range(model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body]):
        if int(model.geom_type[g]) not in (
            int(mujoco.mjtGeom.mjGEOM_CAPSULE),
            int(mujoco.mjtGeom.mjGEOM_CYLINDER),
        ):
            continue
        axis = np.zeros(9)
        mujoco.mju_quat2Mat(axis, model.geom_quat[g])
        axis = axis.reshape(3, 3)[:, 2]
        radius, half = model.geom_size[g, 0], model.geom_size[g, 1]
        for sign in (1.0, -1.0):
            tip = model.geom_pos[g] + sign * (half + radius) * axis
            if np.linalg.norm(tip) > best_dist:
                best, best_dist = tip, float(np.linalg.norm(tip))
    return best


def _grid_cells(feet: NDArray[np.float64], names: list[str]) -> tuple[list[tuple[int, int]], tuple[int, int]]:
    """Cells from foot positions in the base frame: y > 0 left column, y < 0 right, rows by x descending."""
    left = [i for i in range(len(feet)) if feet[i, 1] > 1e-6]
    right = [i for i in range(len(feet)) if feet[i, 1] < -1e-6]
    if len(left) != len(right) or len(left) + len(right) != len(feet):
        where = {n: np.round(f, 3).tolist() for n, f in zip(names, feet, strict=True)}
        raise ValueError(
            f"cannot split the legs evenly into left and right from their feet in the base frame {where}. "
            + HOW_TO_OVERRIDE
        )
    cells: list[tuple[int, int]] = [(0, 0)] * len(feet)
    for col, side in enumerate((left, right)):
        for row, i in enumerate(sorted(side, key=lambda i: -feet[i, 0])):
            cells[i] = (row, col)
    return cells, (len(left), 2)


def _body_ref(model: mujoco.MjModel, body: int) -> str | int:
    """A body's name where it names that body alone, else its id."""
    name = model.body(body).name
    return name if name and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) == body else body


def _imu_site(model: mujoco.MjModel, base: int) -> str | None:
    """The site of an accelerometer or gyro on the base, if the model has one."""
    for s in range(model.nsensor):
        if int(model.sensor_type[s]) in (
            int(mujoco.mjtSensor.mjSENS_ACCELEROMETER),
            int(mujoco.mjtSensor.mjSENS_GYRO),
        ):
            site = int(model.sensor_objid[s])
            if (
                int(model.sensor_objtype[s]) == int(mujoco.mjtObj.mjOBJ_SITE)
                and model.site_bodyid[site] == base
            ):
                return model.site(site).name
    return None
