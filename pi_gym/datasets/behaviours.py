"""What the robot does in a collected episode besides walking: stepping in place, standing, being perturbed.

A contact head trained on walking alone knows only walking; a policy in its first RL episodes stands,
twitches and gets pushed. :data:`BEHAVIOURS` names what ``pi-gym collect --behaviour`` can mix into a dataset:

- ``walk``: the controller walks its gait at the episode's random command (the default, as before);
- ``step``: the controller at a zero command, stepping in place;
- ``stand``: no gait: every joint held at the standing pose (all feet down);
- ``perturb``: the standing pose with small random joint motions (uniform offsets of up to 0.1 rad, new
  every 20 ms: at every step at pi-gym's default 50 Hz, and held as many steps at a faster rate, so that the
  robot moves alike at any sample rate) and small pushes: a horizontal force of up to 30 % of the robot's
  weight on the base for 0.1 s, about once a second.

The joint targets go through the env's own action (position targets, or the motor command's PD rows at the
robot's gains), so they work under both controllers' env settings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..envs import LocomotionEnv


@dataclass(frozen=True)
class Behaviour:
    """One behaviour of :data:`BEHAVIOURS`.

    Example:
        >>> get_behaviour("step").command
        (0.0, 0.0, 0.0)
    """

    name: str
    walks: bool
    """The controller drives the robot; otherwise it holds the standing pose."""
    command: tuple[float, float, float] | None
    """The env's fixed command (None: drawn at each reset)."""
    joint_noise: float = 0.0
    """Largest random joint offset from the standing pose, rad (uniform, new every joint_noise_seconds)."""
    joint_noise_seconds: float = 0.02
    """How long each joint offset is held, s (:meth:`hold_steps`)."""
    push: float = 0.0
    """Largest horizontal push on the base, as a fraction of the robot's weight."""
    push_seconds: float = 0.1
    push_rate: float = 1.0
    """Pushes per second, on average."""

    def hold_steps(self, env: LocomotionEnv) -> int:
        """Steps of ``env`` each joint offset is held: ``joint_noise_seconds`` at its rate, at least one.

        Example:
            >>> get_behaviour("perturb").hold_steps(LocomotionEnv("go1", control_dt=0.004))
            5
        """
        return max(1, round(self.joint_noise_seconds / env.dt))

    def action(self, env: LocomotionEnv, rng: np.random.Generator) -> NDArray[np.float64]:
        """The standing pose with this behaviour's joint noise, in ``env``'s action type (not walking)."""
        offsets = rng.uniform(-self.joint_noise, self.joint_noise, env.model.nu)
        if env.action_type == "motor":
            n = env.model.nu
            gains = np.full(n, env.robot.kp), np.full(n, env.robot.kd)
            return np.stack([env.standing_q + offsets, np.zeros(n), *gains, np.zeros(n)])
        if env.action_type == "position":
            return offsets / env.action_scale
        raise ValueError(f"behaviour {self.name!r} holds a pose: it needs position or motor actions, got "
                         f"{env.action_type!r}")  # fmt: skip


BEHAVIOURS = {
    b.name: b
    for b in (
        Behaviour("walk", walks=True, command=None),
        Behaviour("step", walks=True, command=(0.0, 0.0, 0.0)),
        Behaviour("stand", walks=False, command=(0.0, 0.0, 0.0)),
        Behaviour("perturb", walks=False, command=(0.0, 0.0, 0.0), joint_noise=0.1, push=0.3),
    )
}
"""Behaviours by name."""


def get_behaviour(name: str) -> Behaviour:
    """The behaviour of that name; an unknown name lists the valid ones."""
    if name not in BEHAVIOURS:
        raise ValueError(f"unknown behaviour {name!r}; choose from {list(BEHAVIOURS)}")
    return BEHAVIOURS[name]


class Pusher:
    """Random pushes on the base of ``env`` as ``behaviour`` gives them; call :meth:`step` before each step.

    Example:
        >>> env = LocomotionEnv("go1")
        >>> obs, info = env.reset(seed=0)
        >>> pusher = Pusher(env, get_behaviour("perturb"), np.random.default_rng(0))
        >>> pusher.step()
        >>> env.data.xfrc_applied[env.base_body].shape  # the force and torque on the base, world frame
        (6,)
    """

    def __init__(self, env: LocomotionEnv, behaviour: Behaviour, rng: np.random.Generator) -> None:
        self.env, self.rng = env, rng
        self.weight = float(env.model.body_mass.sum()) * 9.81
        self.peak, self.rate = behaviour.push, behaviour.push_rate
        self.steps = max(1, round(behaviour.push_seconds / env.dt))
        self.left = 0
        env.data.xfrc_applied[:] = 0.0

    def step(self) -> None:
        """Start, hold or end a push (a force on the base body, world frame) for the coming env step."""
        if self.left:
            self.left -= 1
            return
        force = self.env.data.xfrc_applied[self.env.base_body]
        force[:] = 0.0
        if self.peak and self.rng.random() < self.rate * self.env.dt:
            angle = self.rng.uniform(0, 2 * np.pi)
            magnitude = self.rng.uniform(0.3, 1.0) * self.peak * self.weight
            force[:2] = magnitude * np.array([np.cos(angle), np.sin(angle)])
            self.left = self.steps - 1
