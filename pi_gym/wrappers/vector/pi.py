"""The vector PI wrapper: :class:`PIVectorObservation`, every sub-environment encoded in one batched call."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv, VectorWrapper
from numpy.typing import NDArray

from ...bounds import Bounds, BoundsLike
from ...encoding import NanPolicy
from ...morphology import Morphology
from ...signals import DEFAULT_SIGNALS
from ...sources import ObservationSpec
from ..encoder import BatchEncoder, extracts, load_head, sub_env_layout
from ..proprio import ProprioObservation, shared_extraction

if TYPE_CHECKING:
    from ...contact.head import ContactHead


def _extracting(env: VectorEnv, head: ContactHead | None, extraction: dict[str, Any]) -> VectorEnv:
    """``env`` if its sub-environments yield proprioception, else a SyncVectorEnv that extracts.

    The sub-environments of a plain ``SyncVectorEnv`` are reached and wrapped, all sharing one layout and
    bounds resolved on the first.
    """
    if extracts(env.call):
        layouts = env.get_attr("layout")
        given = [k for k in ("morphology", "bounds", "source", "passthrough") if extraction[k] is not None]
        if tuple(extraction["signals"]) not in (DEFAULT_SIGNALS, layouts[0].signals):
            given.append("signals")
        if given:
            raise ValueError(
                f"the sub-environments already extract proprioception, so {given} belong to their "
                "pi_gym.ProprioObservation, not to PIVectorObservation"
            )
        return env
    if not isinstance(env, SyncVectorEnv):
        raise ValueError(
            f"the sub-environments of {env!r} do not yield proprioception, and only a plain SyncVectorEnv's "
            "can be reached from this process: use pi_gym.make_vec(env_id, num_envs, "
            "vectorization_mode='async'), which extracts inside each worker"
        )
    first, shared = shared_extraction(env.envs[0], head, **extraction)
    wrapped = [first, *(ProprioObservation(e, **shared) for e in env.envs[1:])]
    return SyncVectorEnv(
        [lambda e=e: e for e in wrapped], copy=env.copy, autoreset_mode=env.metadata["autoreset_mode"]
    )


class PIVectorObservation(VectorWrapper):
    """Proprioceptive Images for a Gymnasium vector env, all sub-environments encoded in one batched call.

    ``env`` is either a vector env whose sub-environments yield raw samples (each wrapped in
    :class:`ProprioObservation`, as :func:`pi_gym.make_vec` does, so that extraction runs in the workers
    and only encoding in this process), or a plain ``SyncVectorEnv`` such as ``gym.make_vec("Ant-v5", 2)``,
    whose sub-environments this wrapper reaches and wraps itself (taking ``signals``, ``morphology``,
    ``bounds``, ``source``, ``passthrough`` and ``calibration_steps``; resolved once and shared by all).
    An async vector env of unwrapped envs is refused: use :func:`pi_gym.make_vec`.

    Autoreset (see :class:`~pi_gym.wrappers.encoder.BatchEncoder`): in Gymnasium's default next-step mode a
    sub-environment's history restarts from its reset observation on the step after it ended, and no
    other's does; in same-step mode its final PI observation is put in ``info["final_obs"]``.
    ``reset(options={"reset_mask": mask})`` restarts only the masked histories.

    Args:
        env: The vector env.
        window, signals, include_proprio, morphology, bounds, source, passthrough, nan_policy, alpha,
            margin, calibration_steps: As for :class:`~pi_gym.PIObservation`.
        contact_head: Add per-foot contact probabilities, all sub-environments in one batched call (see
            :class:`~pi_gym.PIObservation`; sub-environments that already extract must use its bounds).

    Example:
        >>> import gymnasium as gym
        >>> obs, info = PIVectorObservation(gym.make_vec("Ant-v5", num_envs=2)).reset(seed=0)
        >>> obs["foot_pos"].shape
        (2, 3, 40, 40)
    """

    def __init__(
        self,
        env: VectorEnv,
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
        head = load_head(contact_head)
        extraction = dict(
            signals=signals, morphology=morphology, bounds=bounds, source=source, passthrough=passthrough,
            calibration_steps=calibration_steps,
        )  # fmt: skip
        super().__init__(_extracting(env, head, extraction))
        self.layout, self.bounds = sub_env_layout(self.env.call, self.env.get_attr, "vector env")
        self.pi = BatchEncoder(
            self.env.single_observation_space, self.layout, self.bounds, self.num_envs, window=window,
            include_proprio=include_proprio, nan_policy=nan_policy, alpha=alpha, margin=margin,
            contact_head=head,
            autoreset_mode=self.env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP),
        )  # fmt: skip
        self.encoder, self.contact_head = self.pi.encoder, head
        self.single_observation_space = self.pi.single_observation_space
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray], dict[str, Any]]:
        """Reset the sub-environments (only those in ``options["reset_mask"]`` if given)."""
        mask = None if options is None else options.get("reset_mask")  # read first: the env pops it
        obs, info = self.env.reset(seed=seed, options=options)
        return self.pi.reset(obs, mask), info

    def step(self, actions: Any) -> tuple[dict[str, NDArray], NDArray, NDArray, NDArray, dict[str, Any]]:
        """Step every sub-environment and encode all of them in one call."""
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        pi, finals = self.pi.step(obs, np.logical_or(terminated, truncated), info.get("final_obs"))
        if finals:
            info["final_obs"] = np.array([finals.get(i) for i in range(self.num_envs)], dtype=object)
        return pi, rewards, terminated, truncated, info
