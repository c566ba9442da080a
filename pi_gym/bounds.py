"""Global bounds of the signals: from the user, the MuJoCo model, shipped presets, or recorded samples.

The bounds fix where 0 and 255 lie in every image, so they are part of what a PI means: a contact head
trained with one set of bounds expects the same bounds. :class:`Bounds` records where each signal's bounds
came from and round-trips through JSON. The calibration rollout that measures the bounds no other source
gives is :func:`pi_gym.calibration.calibrate`; :func:`resolve` takes it as a callable, so this module reads
no env.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .encoding import ENCODING_VERSION, SignalGroup, check_bounds
from .signals import SIGNALS, Layout

BoundsLike = Mapping[str, tuple[ArrayLike, ArrayLike]]
"""Bounds as a mapping from signal name to ``(lo, hi)``, each broadcastable to the signal's block shape."""


@dataclass(eq=False)
class Bounds:
    """Global ``(lo, hi)`` of every signal, each of the signal's block shape ``(rows, cols, 3)``.

    Two bounds are equal (``==``) when they bound the same signals with exactly the same float64 values:
    the images are a function of the bounds, and a bound one bit off can move a pixel, so no tolerance.
    JSON round-trips float64 exactly, so bounds saved and loaded compare equal. ``sources`` and ``meta``
    record where the values came from and are not compared.

    Example:
        >>> a = Bounds({"base_ang_vel": (-np.ones((1, 1, 3)), np.ones((1, 1, 3)))})
        >>> Bounds.from_dict(a.to_dict()) == a
        True

    Attributes:
        values: ``signal -> (lo, hi)``.
        sources: ``signal -> "user" | "model" | "preset:<robot>" | "calibrated"``.
        meta: Free-form facts stored with the bounds (robot, legs, calibration settings).
    """

    values: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    sources: dict[str, str] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __eq__(self, other: object) -> bool:
        """Same signals, bit-identical ``lo`` and ``hi`` (see the class docstring)."""
        if not isinstance(other, Bounds):
            return NotImplemented
        return self.values.keys() == other.values.keys() and all(
            np.array_equal(a, b)
            for s, pair in self.values.items()
            for a, b in zip(pair, other.values[s], strict=True)
        )

    __hash__ = None  # mutable

    def groups(self, layout: Layout) -> list[SignalGroup]:
        """One encoder group per signal of ``layout``, with these bounds and the layout's scalar names."""
        return [
            SignalGroup(s, *self.values[s], grid=layout.shape(s)[:2], channel_names=layout.names(s))
            for s in layout.signals
        ]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary."""
        return {
            "encoding_version": ENCODING_VERSION,
            "signals": {
                s: {"lo": lo.tolist(), "hi": hi.tolist(), "source": self.sources.get(s, "user")}
                for s, (lo, hi) in self.values.items()
            },
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Bounds:
        """Inverse of :meth:`to_dict`; validates every bound.

        Raises:
            ValueError: If the dictionary is not a pi-gym bounds file or a bound is invalid.
        """
        if not isinstance(data, Mapping) or not isinstance(data.get("signals"), Mapping):
            raise ValueError(
                f"expected a bounds dictionary with a 'signals' entry, got {type(data).__name__}"
            )
        values, sources = {}, {}
        for s, entry in data["signals"].items():
            try:
                values[s] = check_bounds(entry["lo"], entry["hi"])
            except (KeyError, TypeError) as err:
                raise ValueError(f"bounds of signal {s!r} need 'lo' and 'hi' lists, got {entry!r}") from err
            sources[s] = entry.get("source", "user")
        return cls(values, sources, dict(data.get("meta", {})))

    def save(self, path: str | Path) -> None:
        """Write the bounds to a JSON file."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> Bounds:
        """Read bounds from a JSON file written by :meth:`save`."""
        try:
            data = json.loads(Path(path).read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{path} is not a JSON bounds file: {err}") from None
        return cls.from_dict(data)


def _fit(layout: Layout, signal: str, lo: ArrayLike, hi: ArrayLike) -> tuple[NDArray, NDArray]:
    """Broadcast bounds to the signal's block; padded scalars get [-1, 1] (their constant sits at 0)."""
    shape = layout.shape(signal)
    lo_a, hi_a = (np.asarray(b, dtype=np.float64) for b in (lo, hi))
    try:
        lo_a, hi_a = (np.broadcast_to(b, shape).copy() for b in (lo_a, hi_a))
    except ValueError:
        raise ValueError(
            f"bounds of {signal!r} must broadcast to its block shape {shape} (rows, cols, 3), got shapes "
            f"{lo_a.shape} and {hi_a.shape}"
        ) from None
    pad = layout.padded(signal)
    lo_a[pad], hi_a[pad] = -1.0, 1.0
    try:
        return check_bounds(lo_a, hi_a)
    except ValueError as err:
        raise ValueError(f"bounds of {signal!r}: {err}") from None


def model_bounds(model: mujoco.MjModel, layout: Layout) -> dict[str, tuple[NDArray, NDArray]]:
    """Bounds a MuJoCo model states: joint ranges, actuator torque limits, and the legs' reach.

    ``joint_pos`` needs every joint of the triplets limited; ``joint_torque`` a force limit (or a limited
    motor's control range times its gain) for every joint; ``foot_pos`` is the box of half-width the leg's
    length around its hip at the reference pose.
    """
    legs = [(i, leg) for i, leg in enumerate(layout.morphology.cell_legs()) if leg is not None]
    out: dict[str, tuple[NDArray, NDArray]] = {}
    shape = (*layout.morphology.grid, 3)
    joints = [
        (i, k, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j))
        for i, leg in legs
        for k, j in enumerate(leg.joints)
    ]
    if not joints or any(j < 0 for *_, j in joints):
        return out
    if "joint_pos" in layout.signals and all(model.jnt_limited[j] for *_, j in joints):
        lo, hi = np.zeros(shape), np.zeros(shape)
        for i, k, j in joints:
            r, c = divmod(i, shape[1])
            lo[r, c, k], hi[r, c, k] = model.jnt_range[j]
        out["joint_pos"] = _fit(layout, "joint_pos", lo, hi)
    if "joint_torque" in layout.signals:
        limits = [_torque_limit(model, j) for *_, j in joints]
        if all(lim is not None for lim in limits):
            lo, hi = np.zeros(shape), np.zeros(shape)
            for (i, k, _), lim in zip(joints, limits, strict=True):
                r, c = divmod(i, shape[1])
                lo[r, c, k], hi[r, c, k] = -lim, lim
            out["joint_torque"] = _fit(layout, "joint_torque", lo, hi)
    if "foot_pos" in layout.signals:
        out["foot_pos"] = _fit(layout, "foot_pos", *_reach_box(model, layout, legs))
    return out


def _torque_limit(model: mujoco.MjModel, joint: int) -> float | None:
    for a in range(model.nu):
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_trnid[a, 0] != joint:
            continue
        gear = abs(model.actuator_gear[a, 0])
        if model.actuator_forcelimited[a]:
            return gear * float(np.max(np.abs(model.actuator_forcerange[a])))
        motor = model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED and model.actuator_biastype[a] == 0
        if motor and model.actuator_ctrllimited[a]:
            return (
                gear * abs(model.actuator_gainprm[a, 0]) * float(np.max(np.abs(model.actuator_ctrlrange[a])))
            )
    return None


def _reach_box(model: mujoco.MjModel, layout: Layout, legs: list) -> tuple[NDArray, NDArray]:
    shape = (*layout.morphology.grid, 3)
    lo, hi = -np.ones(shape), np.ones(shape)
    for (i, _), (hip, length) in zip(legs, _leg_chains(model, layout, legs), strict=True):
        r, c = divmod(i, shape[1])
        lo[r, c], hi[r, c] = hip - length, hip + length
    return lo, hi


def _leg_chains(model: mujoco.MjModel, layout: Layout, legs: list) -> list[tuple[NDArray, float]]:
    """Each leg's hip (base frame) and length (its links from hip to foot tip) at the reference pose."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, layout.morphology.base)
    if base < 0:
        raise ValueError(f"the morphology's base {layout.morphology.base!r} is not a body of the model")
    rot, origin = data.xmat[base].reshape(3, 3), data.xpos[base]
    chains = []
    for _, leg in legs:
        foot = (
            leg.foot
            if isinstance(leg.foot, int)
            else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, leg.foot)
        )
        if not 0 < foot < model.nbody:
            raise ValueError(f"leg {leg.name}'s foot {leg.foot!r} is not a body of the model")
        chain = [foot]
        while model.body_parentid[chain[-1]] != base:
            if chain[-1] == 0:  # the world: the foot hangs from another tree
                raise ValueError(
                    f"leg {leg.name}'s foot {leg.foot!r} is not below the base {model.body(base).name!r}"
                )
            chain.append(int(model.body_parentid[chain[-1]]))
        points = [data.xpos[b] for b in reversed(chain)]
        points.append(data.xpos[foot] + data.xmat[foot].reshape(3, 3) @ np.asarray(leg.foot_offset))
        length = sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(points))
        chains.append((rot.T @ (points[0] - origin), length))
    return chains


def leg_lengths(model: mujoco.MjModel, layout: Layout) -> dict[str, float]:
    """Each leg's length in metres: the sum of its links from the hip to the foot tip, at the reference pose.

    The length scale of :func:`froude_scaled` (and the half-width of ``model_bounds``' ``foot_pos`` box).

    Example:
        >>> import pi_gym
        >>> env = pi_gym.make("pi_gym/Go1-v0")
        >>> leg_lengths(env.unwrapped.model, env.layout)["LF"]  # hip link, thigh and calf
        0.506
    """
    legs = [leg for leg in layout.morphology.cell_legs() if leg is not None]
    chains = _leg_chains(model, layout, list(enumerate(legs)))
    return {leg.name: length for leg, (_, length) in zip(legs, chains, strict=True)}


FROUDE_EXPONENTS: dict[str, tuple[float, float]] = {
    "rad": (0.0, 0.0),
    "rad/s": (-0.5, 0.0),
    "m": (1.0, 0.0),
    "m/s": (0.5, 0.0),
    "m/s^2": (0.0, 0.0),
    "N": (0.0, 1.0),
    "N m": (1.0, 1.0),
}
"""Exponents ``(a, b)`` of each signal unit under dynamic similarity: a quantity scales by ``λ^a μ^b``
between two robots of length ratio ``λ`` and mass ratio ``μ`` that move at the same Froude number (gravity
the same, so times scale by ``λ^0.5``: lengths by ``λ``, velocities by ``λ^0.5``, angular rates by
``λ^-0.5``, accelerations and angles by 1, forces by ``μ``, torques by ``μ λ``)."""


def froude_scaled(bounds: Bounds, length_ratio: float, mass_ratio: float = 1.0) -> Bounds:
    """Bounds of one robot carried to a dynamically similar one ``length_ratio`` times as long.

    Each signal's ``lo`` and ``hi`` are multiplied by its unit's :data:`FROUDE_EXPONENTS` factor, so that a
    robot's PIs of a gait at the same Froude number look like the reference robot's, from its size alone.

    Args:
        bounds: The reference robot's bounds.
        length_ratio: Leg length of the new robot over the reference's (:func:`leg_lengths`).
        mass_ratio: Mass of the new robot over the reference's (scales forces and torques only).

    Raises:
        ValueError: If a ratio is not a positive finite number, or a signal is not one of pi-gym's.

    Example:
        >>> b = Bounds({"base_ang_vel": (-np.ones((1, 1, 3)), np.ones((1, 1, 3)))})
        >>> froude_scaled(b, 0.25).values["base_ang_vel"][1][0, 0]  # rates scale by 0.25^-0.5
        array([2., 2., 2.])
    """
    for name, ratio in (("length_ratio", length_ratio), ("mass_ratio", mass_ratio)):
        if not (np.isfinite(ratio) and ratio > 0):
            raise ValueError(f"{name} must be a positive finite number, got {ratio}")
    unknown = sorted(set(bounds.values) - set(SIGNALS))
    if unknown:
        raise ValueError(f"cannot scale bounds of signals {unknown}: no unit known; known: {list(SIGNALS)}")
    values = {}
    for s, (lo, hi) in bounds.values.items():
        a, b = FROUDE_EXPONENTS[SIGNALS[s].unit]
        factor = length_ratio**a * mass_ratio**b
        values[s] = check_bounds(lo * factor, hi * factor)
    meta = {"froude_scaled": {"from": bounds.meta, "length_ratio": length_ratio, "mass_ratio": mass_ratio}}
    return Bounds(values, dict(bounds.sources), meta)


def preset_bounds(robot: str | None, layout: Layout) -> dict[str, tuple[NDArray, NDArray]]:
    """Bounds shipped with pi-gym for a supported robot (empty for an unknown robot)."""
    if robot is None:
        return {}
    path = resources.files("pi_gym") / "presets" / f"{robot}.json"
    if not path.is_file():
        return {}
    preset = Bounds.from_dict(json.loads(path.read_text()))
    return {s: _fit(layout, s, *preset.values[s]) for s in layout.signals if s in preset.values}


def resolve(
    layout: Layout,
    user: BoundsLike | Bounds | None = None,
    model: mujoco.MjModel | None = None,
    robot: str | None = None,
    calibrate: Callable[[list[str]], Bounds] | None = None,
) -> Bounds:
    """Bounds for every signal of ``layout``, taken in order from the user, the model, presets, calibration.

    Args:
        layout: Signals and morphology.
        user: Bounds given by the user (datasheet values); win over everything.
        model: MuJoCo model to read joint ranges and actuator limits from.
        robot: Preset name (see :func:`preset_bounds`).
        calibrate: Called with the signals still missing; returns their calibrated bounds.

    Raises:
        ValueError: If a signal has no bounds from any source; the message lists the ways to give them.
    """
    user_values = user.values if isinstance(user, Bounds) else dict(user or {})
    unknown = sorted(set(user_values) - set(layout.signals))
    if unknown:
        raise ValueError(
            f"bounds given for signals {unknown} that are not observed; observed: {list(layout.signals)}"
        )
    values: dict[str, tuple[NDArray, NDArray]] = {}
    sources: dict[str, str] = {}
    candidates = [
        ("user", {s: _fit(layout, s, *b) for s, b in user_values.items()}),
        ("model", model_bounds(model, layout) if model is not None else {}),
        (f"preset:{robot}", preset_bounds(robot, layout)),
    ]
    for name, found in candidates:
        for s, b in found.items():
            if s not in values:
                values[s], sources[s] = b, name
    missing = [s for s in layout.signals if s not in values]
    if missing and calibrate is not None:
        calibrated = calibrate(missing)
        if lacking := [s for s in missing if s not in calibrated.values]:
            raise ValueError(f"calibration was asked for {missing} and gave no bounds for {lacking}")
        for s in missing:
            values[s], sources[s] = _fit(layout, s, *calibrated.values[s]), "calibrated"
        missing = []
    if missing:
        raise ValueError(
            f"no global bounds for signals {missing}: give them as bounds={{signal: (lo, hi)}}, load a file "
            "with "
            "pi_gym.Bounds.load, or run pi_gym.calibrate(env) on an env that can be copied"
        )
    meta = {"robot": robot, "legs": [leg.name if leg else None for leg in layout.morphology.cell_legs()]}
    return Bounds({s: values[s] for s in layout.signals}, {s: sources[s] for s in layout.signals}, meta)


def percentile_bounds(
    samples: NDArray[np.float64],
    layout: Layout,
    percentiles: tuple[float, float] = (0.5, 99.5),
    margin: float = 0.1,
) -> Bounds:
    """Bounds from recorded sample vectors ``(steps, layout.size)``: percentiles widened by ``margin``.

    A scalar that barely moved gets a band of ``max(1e-3, 10 % of its value)`` around it.
    """
    p_lo, p_hi = np.percentile(samples, percentiles, axis=0)
    span = p_hi - p_lo
    width = np.maximum(1e-3, 0.1 * np.abs(p_lo))
    flat = span < 1e-9 * (1 + np.abs(p_lo))
    lo = np.where(flat, p_lo - width, p_lo - margin * span)
    hi = np.where(flat, p_hi + width, p_hi + margin * span)
    values = {
        s: _fit(layout, s, lo[sl].reshape(layout.shape(s)), hi[sl].reshape(layout.shape(s)))
        for s, sl in layout.slices().items()
    }
    meta = {"percentiles": list(percentiles), "margin": margin, "steps": len(samples)}
    return Bounds(values, dict.fromkeys(values, "calibrated"), meta)
