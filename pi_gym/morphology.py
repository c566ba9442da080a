"""The legs of a robot, where they sit in the PI grid, and their discovery from a MuJoCo model."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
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
        try:
            rows, cols = (int(n) for n in self.grid)
        except (TypeError, ValueError):
            rows = cols = 0
        if rows < 1 or cols < 1:
            raise ValueError(f"grid is (rows, cols) of the legs' cells, both >= 1; got {self.grid!r}")
        object.__setattr__(self, "grid", (rows, cols))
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
                known = [f.name for f in fields(Leg)]
                if unknown := sorted(set(entry) - set(known)):
                    raise ValueError(f"a leg has no entries {unknown}; its entries are {known}")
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
        """Discover the legs of any legged MuJoCo model, floating-base or planar.

        The rules, applied at the model's reference pose ``qpos0`` (base frame: x forward, y left):

        - **Base**: the body with a free joint, or, for a planar robot (HalfCheetah, Hopper, Walker2d), the
          body its root joints move: a child of the world with slide joints, one of them vertical, and a
          hinge. ``base`` names it explicitly.
        - **Limbs**: the chains of bodies from the base to each leaf that carry a hinge. A body on the way to
          several leaves (a humanoid's waist and pelvis) belongs to the trunk, never to a limb: a limb
          starts below its chain's last branching. A branch without a hinge of its own (a sensor or toe
          body off a shank) is no limb; of such branches the lowest leaf stays, as the limb's foot.
        - **Legs are the long limbs**: those whose reach (base origin to foot tip) is at least half the
          longest reach. A humanoid's arms reach about a third as far as its legs, so they are not legs.
        - **Triplet**: a leg's first three hinges from the base out; a leg with more than three that has a
          hinge about the base's forward axis (abduction), one about its lateral axis (flexion) and a later
          one about the lateral axis (knee) takes those three (a humanoid's ``hip_x, hip_y, knee``).
        - **Grid**: feet left (y > 0) and right (y < 0) form two columns, rows front to back: a quadruped
          ``LF RF / LH RH`` (2 x 2), a biped ``L R`` (1 x 2), a hexapod 3 x 2. Feet all in the sagittal
          plane (planar robots) form one column front to back (HalfCheetah ``F / H``, 2 x 1), or one row
          in model order where they share their x too (Walker2d, Hopper), named after their foot bodies.

        The foot is the limb's leaf body, its tip the far end of the leaf's capsule (if it has one).

        Raises:
            ValueError: If the model has no floating or planar base, or no leg, or the legs cannot be split
                evenly into a left and a right column; the message says how to give the morphology.

        Example:
            >>> import gymnasium as gym
            >>> m = Morphology.from_mujoco(gym.make("Walker2d-v5").unwrapped.model)
            >>> m.grid, [leg.joints[-1] for leg in m.legs]
            ((1, 2), ['foot_joint', 'foot_left_joint'])
        """
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        base_id = _find_base(model, data, base)
        rot, origin = data.xmat[base_id].reshape(3, 3), data.xpos[base_id]
        limbs = _limbs(model, data, base_id)
        if not limbs:
            raise ValueError(
                f"body {model.body(base_id).name!r} has no leg (no chain with a hinge). {HOW_TO_OVERRIDE}"
            )
        offsets = [_foot_offset(model, limb[-1]) for limb in limbs]
        feet = np.array(
            [
                rot.T @ (data.xpos[limb[-1]] + data.xmat[limb[-1]].reshape(3, 3) @ offset - origin)
                for limb, offset in zip(limbs, offsets, strict=True)
            ]
        )
        reach = np.linalg.norm(feet, axis=1)
        legs_at = [i for i in range(len(limbs)) if reach[i] >= 0.5 * reach.max()]
        names = [model.body(limbs[i][-1]).name or f"leg{n}" for n, i in enumerate(legs_at)]
        cells, grid, leg_names = _grid_cells(feet[legs_at], names)
        legs = []
        for i, cell, name in zip(legs_at, cells, leg_names, strict=True):
            joints = tuple(model.joint(j).name for j in _triplet(data, rot, _hinges(model, limbs[i])))
            legs.append(Leg(name, cell, joints, _body_ref(model, limbs[i][-1]), tuple(offsets[i])))
        legs.sort(key=lambda leg: leg.cell)
        return cls(model.body(base_id).name, tuple(legs), grid, _imu_site(model, base_id))


def _find_base(model: mujoco.MjModel, data: mujoco.MjData, base: str | None) -> int:
    if base is not None:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base)
        if body < 0:
            raise ValueError(f"no body named {base!r} in the model")
        return body
    free = [
        int(model.jnt_bodyid[j])
        for j in range(model.njnt)
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)
    ] or _planar_roots(model, data)
    if not free:
        raise ValueError(
            "the model has no floating base (no free joint) and no planar one (a body on the world with "
            f"slide joints, one vertical, and a hinge), so it is not a legged robot. {HOW_TO_OVERRIDE}"
        )
    if len(free) > 1:
        names = [model.body(b).name for b in free]
        raise ValueError(
            f"the model has several free bodies {names}; pass base=... to pick the robot's trunk"
        )
    return free[0]


def _planar_roots(model: mujoco.MjModel, data: mujoco.MjData) -> list[int]:
    """Children of the world that move on slide joints, one of them vertical, and a hinge."""
    roots = []
    for body in range(1, model.nbody):
        if model.body_parentid[body] != 0:
            continue
        joints = range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        types = [int(model.jnt_type[j]) for j in joints]
        vertical = any(
            t == int(mujoco.mjtJoint.mjJNT_SLIDE) and abs(data.xaxis[j][2]) > 0.9
            for j, t in zip(joints, types, strict=True)
        )
        if vertical and int(mujoco.mjtJoint.mjJNT_HINGE) in types:
            roots.append(body)
    return roots


def _limbs(model: mujoco.MjModel, data: mujoco.MjData, base: int) -> list[list[int]]:
    """The limbs below ``base``: each leaf chain with a hinge, less the trunk bodies it shares with others."""
    chains = [chain for chain in _leaf_chains(model, base) if _hinges(model, chain)]
    while True:
        shared = Counter(b for chain in chains for b in chain)
        limbs = [[b for b in chain if shared[b] == 1] for chain in chains]
        twigs = [i for i, limb in enumerate(limbs) if not _hinges(model, limb)]
        if not twigs:
            return limbs
        del chains[max(twigs, key=lambda i: data.xpos[chains[i][-1]][2])]


def _triplet(data: mujoco.MjData, rot: NDArray[np.float64], hinges: list[int]) -> list[int]:
    """A leg's (HAA, HFE, KFE) hinges: the first three, or by their axes where a leg has more."""
    if len(hinges) > 3:
        axes = [np.abs(rot.T @ data.xaxis[j]) > 0.9 for j in hinges]
        haa = next((k for k, a in enumerate(axes) if a[0]), None)
        hfe = next((k for k, a in enumerate(axes) if a[1]), None)
        kfe = None if hfe is None else next((k for k in range(hfe + 1, len(axes)) if axes[k][1]), None)
        if haa is not None and kfe is not None:
            return [hinges[haa], hinges[hfe], hinges[kfe]]
    return hinges[:3]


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


def _grid_cells(
    feet: NDArray[np.float64], names: list[str]
) -> tuple[list[tuple[int, int]], tuple[int, int], list[str]]:
    """Cells, grid and leg names from the foot tips in the base frame (see :meth:`Morphology.from_mujoco`)."""
    n = len(feet)
    if np.all(np.abs(feet[:, 1]) <= 1e-6):  # a planar robot: every foot in the sagittal plane
        if np.ptp(feet[:, 0]) <= 1e-6:
            return [(0, i) for i in range(n)], (1, n), names
        order = sorted(range(n), key=lambda i: -feet[i, 0])
        cells = [(order.index(i), 0) for i in range(n)]
        rows = ROW_NAMES.get(n, ()) if n > 1 else ()
        return cells, (n, 1), [rows[r] if rows else names[i] for i, (r, _) in enumerate(cells)]
    left = [i for i in range(n) if feet[i, 1] > 1e-6]
    right = [i for i in range(n) if feet[i, 1] < -1e-6]
    if len(left) != len(right) or len(left) + len(right) != n:
        where = {name: np.round(f, 3).tolist() for name, f in zip(names, feet, strict=True)}
        raise ValueError(
            f"cannot split the legs evenly into left and right from their feet in the base frame {where}. "
            + HOW_TO_OVERRIDE
        )
    cells: list[tuple[int, int]] = [(0, 0)] * n
    for col, side in enumerate((left, right)):
        for row, i in enumerate(sorted(side, key=lambda i: -feet[i, 0])):
            cells[i] = (row, col)
    rows = ROW_NAMES.get(len(left))
    return cells, (len(left), 2), [f"{'LR'[c]}{rows[r] if rows else r}" for r, c in cells]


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
