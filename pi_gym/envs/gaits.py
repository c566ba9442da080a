"""Reference gaits: trot and crawl controllers that walk the locomotion robots at commanded velocities.

A phase clock runs each leg through stance (the foot moves backward under the body at the commanded
velocity) and swing (the foot lifts and flies to a Raibert touchdown point). Foot targets, in the base frame,
become joint targets through analytic 3-DoF inverse kinematics built from the model's own link geometry
(:mod:`~pi_gym.envs.kinematics`), and the environment's joint PD tracks them. The controller reads the true
base velocity (it is a data generator, not an estimator).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .kinematics import LeggedEnv, LegsIK, leg_kinematics
from .kinematics import com_offset as com_offset  # re-exported: pi_gym/envs/mpc/controller.py imports it here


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
    """Trot or crawl for a :class:`~pi_gym.envs.LocomotionEnv`, following its command.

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
        env: LeggedEnv,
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
        """The env action (normalized joint targets) for this control step."""
        q = self.joint_targets()
        return np.clip((q - self.env.standing_q) / self.env.action_scale, -1.0, 1.0).astype(np.float32)
