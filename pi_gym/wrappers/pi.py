"""The single-env PI wrapper: :class:`PIObservation`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..bounds import Bounds, BoundsLike
from ..encoding import NanPolicy
from ..morphology import Morphology
from ..signals import DEFAULT_SIGNALS
from ..sources import ObservationSpec
from .encoder import BatchEncoder, load_head
from .proprio import ProprioObservation

if TYPE_CHECKING:
    from ..contact.head import ContactHead

_NOT_DONE = np.zeros(1, dtype=bool)


def _batch(obs: Any) -> Any:
    """One observation as a batch of one."""
    return {k: np.asarray(v)[None] for k, v in obs.items()} if isinstance(obs, dict) else obs[None]


class PIObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Observation wrapper that turns a legged robot's proprioception into streaming Proprioceptive Images.

    The observation is a ``Dict`` with one ``Box(0, 255, (3, rows*2w, cols*2w), uint8)`` per leg signal
    (a quadruped's legs tiled ``LF RF / LH RH``) and one ``Box(0, 255, (3, 2w, 2w), uint8)`` per trunk signal,
    plus the raw sample under ``"proprio"`` when ``include_proprio``, per-foot contact probabilities
    ``Box(0, 1, (n_legs,), float32)`` under ``"contact"`` when ``contact_head`` is given, and the env's own
    entries named by ``passthrough`` unchanged. At reset every window is filled with the first sample; each
    step appends one.

    Args:
        env: Any legged environment (see :class:`ProprioObservation`), or a ProprioObservation (then
            ``signals``, ``morphology``, ``bounds``, ``source`` and ``passthrough`` are taken from it).
        window: Window length ``w >= 3``.
        signals: Signal names; the default is the paper's six.
        include_proprio: Also return the raw sample vector under ``"proprio"``.
        morphology: Legs and grid; discovered from the MuJoCo model when omitted.
        bounds: Global bounds per signal (see :class:`ProprioObservation`).
        source: Read the signals from the env's observation: ``{signal: (key, indices)}``.
        passthrough: Entries of the env's ``Dict`` observation to keep as they are, e.g.
            ``("command", "last_action")``. ``None`` (default): for pi-gym's own envs (``pi_gym/B2-v0``
            etc.) the entries that are not proprioception, ``command`` and ``last_action``; none for other
            envs. ``()``: none.
        nan_policy: ``"raise"`` (a NaN or inf raises ``ValueError`` naming the signal) or ``"hold"`` (reuse
            that signal's last finite value).
        alpha: Spike-gate sensitivity.
        margin: Local-range widening.
        calibration_steps: Length of the calibration rollout for signals no other source bounds.
        contact_head: A pretrained contact head (its name, e.g. ``"b2"``, a directory written by
            ``pi-gym train-contact``, or a :class:`~pi_gym.contact.ContactHead`) whose per-foot contact
            probabilities are added under ``"contact"``. A head of PIs: its bounds are used unless
            ``bounds`` is given, and the PIs must be those it was trained on (signals, legs, window, bounds,
            sample rate), else ``ValueError``. A head of raw windows (e.g. ``"b2-mlp"``) reads the last
            ``window`` samples from the wrapper's histories; signals, legs, window and rate must match.

    Example:
        >>> import gymnasium as gym
        >>> env = PIObservation(gym.make("Ant-v5"))
        >>> obs, info = env.reset(seed=0)
        >>> obs["joint_pos"].shape, obs["base_ang_vel"].shape
        ((3, 40, 40), (3, 20, 20))
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        window: int = 10,
        signals: Sequence[str] = DEFAULT_SIGNALS,
        include_proprio: bool = False,
        morphology: Morphology | None = None,
        bounds: BoundsLike | Bounds | None = None,
        source: ObservationSpec | None = None,
        passthrough: Sequence[str] | None = None,
        nan_policy: NanPolicy = "raise",
        alpha: float = 1.0,
        margin: float = 0.05,
        calibration_steps: int = 2000,
        contact_head: str | Path | ContactHead | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, window=window, signals=signals, include_proprio=include_proprio, morphology=morphology,
            bounds=bounds, source=source, passthrough=passthrough, nan_policy=nan_policy, alpha=alpha,
            margin=margin, calibration_steps=calibration_steps, contact_head=contact_head,
        )  # fmt: skip
        self.contact_head = load_head(contact_head, env)
        if not isinstance(env, ProprioObservation):
            if self.contact_head is not None and bounds is None:
                bounds = self.contact_head.bounds_for(env)
            env = ProprioObservation(
                env, signals=signals, morphology=morphology, bounds=bounds, source=source,
                passthrough=passthrough, calibration_steps=calibration_steps,
            )  # fmt: skip
        gym.Wrapper.__init__(self, env)
        if self.contact_head is not None:
            self.contact_head.check_env(env)
        self.layout, self.bounds = env.layout, env.bounds
        self.pi = BatchEncoder(
            env.observation_space, self.layout, self.bounds, 1, window=window,
            include_proprio=include_proprio, nan_policy=nan_policy, alpha=alpha, margin=margin,
            contact_head=self.contact_head,
        )  # fmt: skip
        self.encoder = self.pi.encoder
        self.observation_space = self.pi.single_observation_space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray], dict[str, Any]]:
        """Reset the env; every window starts filled with the first sample."""
        obs, info = self.env.reset(seed=seed, options=options)
        return {k: v[0] for k, v in self.pi.reset(_batch(obs)).items()}, info

    def step(self, action: Any) -> tuple[dict[str, NDArray], SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env and append its sample to the windows."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        pi, _ = self.pi.step(_batch(obs), _NOT_DONE)
        return {k: v[0] for k, v in pi.items()}, reward, terminated, truncated, info
