"""Calibration: global bounds measured on a rollout of random actions, for signals no other source bounds.

It reads samples as the wrappers do (:mod:`pi_gym.sources`) and turns them into :class:`~pi_gym.bounds.Bounds`
(:func:`~pi_gym.bounds.percentile_bounds`), so it sits above both: :func:`~pi_gym.bounds.resolve` gets it as
a callable.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .adapters import mujoco_state, reset_pair
from .bounds import Bounds, percentile_bounds
from .morphology import Morphology
from .signals import DEFAULT_SIGNALS
from .sources import ObservationSpec, SampleReader, build_source


def copy_env(env: gym.Env) -> gym.Env:
    """A separate copy of ``env``: re-made from its spec if it has one, deep-copied otherwise."""
    spec = getattr(env.unwrapped, "spec", None) or getattr(env, "spec", None)
    if spec is not None:
        return gym.make(spec)
    return copy.deepcopy(env.unwrapped)


def _random_actions(env: gym.Env, seed: int) -> Callable[[], Any]:
    """Uniform random actions; over the actuators' control ranges where the action space is unbounded."""
    space = env.action_space
    state = mujoco_state(env)
    if isinstance(space, spaces.Box) and not space.is_bounded() and state is not None:
        model = state[0]
        if space.shape == (model.nu,) and model.actuator_ctrllimited.all():
            rng = np.random.default_rng(seed)
            low, high = model.actuator_ctrlrange.T
            return lambda: rng.uniform(low, high).astype(space.dtype)
    space.seed(seed)
    return space.sample


def calibrate(
    env: gym.Env,
    steps: int = 2000,
    signals: Sequence[str] = DEFAULT_SIGNALS,
    *,
    morphology: Morphology | None = None,
    source: ObservationSpec | None = None,
    seed: int = 0,
    percentiles: tuple[float, float] = (0.5, 99.5),
    margin: float = 0.1,
) -> Bounds:
    """Global bounds from a rollout of random actions on a separate copy of ``env``.

    ``env`` itself is not stepped: a copy is made from its spec (or deep-copied). Actions are uniform over
    the action space, or, where it is unbounded, over the MuJoCo actuators' control ranges. The bounds are the
    ``percentiles`` of every scalar over ``steps`` steps, widened by ``margin`` of their span on each side.

    Example:
        >>> import gymnasium as gym
        >>> bounds = calibrate(gym.make("Ant-v5"), steps=200)
        >>> sorted(bounds.values) == sorted(DEFAULT_SIGNALS)
        True
    """
    if steps < 2:
        raise ValueError(f"calibration needs at least 2 steps, got {steps}")
    twin = copy_env(env)
    try:
        layout, src = build_source(twin, signals, morphology, source)
        unit = Bounds({s: (-np.ones(layout.shape(s)), np.ones(layout.shape(s))) for s in layout.signals})
        read = SampleReader(twin, layout, src, unit)
        action = _random_actions(twin, seed)
        samples = [read(reset_pair(twin.reset(seed=seed))[0])]
        while len(samples) < steps:
            obs, _, terminated, truncated, _ = twin.step(action())
            samples.append(read(obs))
            if terminated or truncated:
                samples.append(read(reset_pair(twin.reset())[0]))
    finally:
        twin.close()
    data = np.asarray(samples[:steps])
    if not np.all(np.isfinite(data)):
        raise ValueError("the calibration rollout produced non-finite signals (a simulator blow-up?)")
    bounds = percentile_bounds(data, layout, percentiles, margin)
    bounds.meta.update(seed=seed, policy="uniform random actions")
    return bounds
