"""The encoding stage every PI wrapper shares: one :class:`BatchEncoder` for a batch of sample streams.

It owns the histories, their restarts after an episode ends (next-step or same-step autoreset) and the
final observations, once, so that :class:`~pi_gym.PIObservation`, :class:`~pi_gym.PIVectorObservation` and
the SB3 :class:`~pi_gym.wrappers.sb3.PIVecEnv` are thin (as SB3's ``StackedObservations`` is behind
``VecFrameStack``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from ..bounds import Bounds
from ..encoding import PIEncoder
from ..signals import Layout
from ..sources import SAMPLE_KEY, WINDOW_KEY
from .config import EncodingConfig

if TYPE_CHECKING:
    from pathlib import Path

    import gymnasium as gym

    from ..contact.head import ContactHead


def load_head(
    contact_head: str | Path | ContactHead | None, env: gym.Env | None = None
) -> ContactHead | None:
    """The contact head asked for, if any (one made per robot, for ``env``'s); torch is imported only then.

    Example:
        >>> load_head(None) is None, load_head("b2").card.name
        (True, 'b2')
    """
    if contact_head is None:
        return None
    from ..contact.head import load_contact_head

    return load_contact_head(contact_head, env)


def extracts(call: Callable[..., Sequence[Any]]) -> bool:
    """Whether every sub-environment yields proprioception, asked through the vector env's ``call``.

    ``call`` is a Gymnasium vector env's ``call`` or an SB3 ``VecEnv``'s ``env_method``; asking
    ``has_wrapper_attr`` raises in no worker, where ``get_attr`` would shut an async one down.

    Example:
        >>> import gymnasium as gym, pi_gym
        >>> venv = gym.make_vec("Ant-v5", 2, wrappers=[pi_gym.ProprioObservation])
        >>> extracts(venv.call), extracts(gym.make_vec("Ant-v5", 2).call)
        (True, False)
    """
    return all(call("has_wrapper_attr", "layout"))


def sub_env_config(
    call: Callable[..., Sequence[Any]],
    get_attr: Callable[[str], Sequence[Any]],
    config: EncodingConfig,
    what: str,
) -> tuple[Layout, EncodingConfig]:
    """The one layout every sub-environment of a vector env reports, and ``config`` with their extraction.

    Args:
        call: The vector env's ``call`` (Gymnasium) or ``env_method`` (SB3).
        get_attr: Its ``get_attr``.
        config: The settings given to the wrapper around it (see :meth:`EncodingConfig.adopt`).
        what: What the vector env is, for the error messages.

    Raises:
        ValueError: If the sub-environments do not extract, or do not share their layout and bounds, or
            ``config`` sets extraction fields that differ from theirs.

    Example:
        >>> import gymnasium as gym, pi_gym
        >>> venv = gym.make_vec("Ant-v5", 2, wrappers=[pi_gym.ProprioObservation])
        >>> layout, config = sub_env_config(venv.call, venv.get_attr, EncodingConfig(window=5), "vector env")
        >>> layout.signals == config.signals, config.window
        (True, 5)
    """
    if not extracts(call):
        raise ValueError(
            f"the sub-environments of this {what} do not yield proprioception: wrap each in "
            "pi_gym.ProprioObservation (pi_gym.make_vec does this)"
        )
    layouts, resolved = list(get_attr("layout")), list(get_attr("config"))
    if any(lay != layouts[0] for lay in layouts[1:]):
        raise ValueError(
            "sub-environments observe different signals or morphologies; a batch needs one layout"
        )
    if any(c.bounds != resolved[0].bounds for c in resolved[1:]):
        raise ValueError("sub-environments use different bounds; pass bounds=... so all share one set")
    given = get_attr("given_config")[0]
    return layouts[0], config.adopt(given, resolved[0], f"each sub-environment of this {what}")


class BatchEncoder:
    """PI observations of ``num_envs`` streams of :class:`~pi_gym.ProprioObservation` observations.

    Each stream's observation is its sample vector, or a ``Dict`` of the sample (``"proprio"``) and
    pass-through entries; a batch stacks them. The PI observation holds the images, the sample (with
    ``include_proprio``), the contact probabilities (with ``contact_head``) and the pass-through entries.

    Autoreset (:meth:`step`): in ``NEXT_STEP`` mode the observation after an episode's last one is the next
    episode's first, so that stream's history restarts on it; in ``SAME_STEP`` mode (SB3's too) the step's
    observation already is the next episode's first and the episode's last comes separately: it is encoded
    onto the old history to give the final PI observation, then the history restarts. ``DISABLED``: no
    restart but those :meth:`reset` asks for.

    Args:
        proprio_space: The observation space of one stream (a ProprioObservation's).
        layout: Signals and morphology of the samples.
        bounds: Their global bounds.
        num_envs: Number of streams.
        config: The settings (:class:`~pi_gym.EncodingConfig`); this uses ``window``, ``include_proprio``,
            ``nan_policy``, ``alpha``, ``margin`` and ``contact_head`` (a head trained on these PIs, or on
            raw windows of these signals, which it is given from the histories); the layout and bounds
            given stand for its extraction fields.
        autoreset_mode: How the streams restart after an episode ends.
        **settings: The fields of :class:`~pi_gym.EncodingConfig` as keywords, instead of ``config``.

    Example:
        >>> import gymnasium as gym, pi_gym
        >>> env = pi_gym.ProprioObservation(gym.make("Ant-v5"))
        >>> encoder = BatchEncoder(env.observation_space, env.layout, env.bounds, 1, window=10)
        >>> encoder.reset(env.reset(seed=0)[0][None])["joint_pos"].shape
        (1, 3, 40, 40)
    """

    def __init__(
        self,
        proprio_space: spaces.Space,
        layout: Layout,
        bounds: Bounds,
        num_envs: int,
        /,
        *,
        config: EncodingConfig | None = None,
        autoreset_mode: AutoresetMode = AutoresetMode.DISABLED,
        **settings: Any,
    ) -> None:
        config = EncodingConfig.build(config, **settings)
        self.contact_head = load_head(config.contact_head)
        self.config = config.replace(
            signals=layout.signals,
            morphology=layout.morphology,
            bounds=bounds,
            contact_head=self.contact_head,
        )
        """The settings, with the signals, morphology and bounds encoded here and the contact head loaded."""
        self.layout, self.autoreset_mode = layout, AutoresetMode(autoreset_mode)
        extra = dict(proprio_space.spaces) if isinstance(proprio_space, spaces.Dict) else {}
        extra.pop(SAMPLE_KEY, None)
        self.passthrough = tuple(extra)
        window = config.window
        self.pi_encoder = PIEncoder(
            bounds.groups(layout), window, num_envs, alpha=config.alpha, margin=config.margin,
            nan_policy=config.nan_policy,
        )  # fmt: skip
        """The streaming encoder of the images, which holds the histories."""
        entries: dict[str, spaces.Space] = {
            s: spaces.Box(
                0, 255, (3, 2 * window * layout.shape(s)[0], 2 * window * layout.shape(s)[1]), np.uint8
            )
            for s in layout.signals
        }
        if config.include_proprio:
            entries[SAMPLE_KEY] = spaces.Box(-np.inf, np.inf, (layout.size,), np.float64)
        if self.contact_head is not None:
            self.contact_head.check(layout, bounds, window)
            entries["contact"] = spaces.Box(0.0, 1.0, (len(self.contact_head.legs),), np.float32)
        self.single_observation_space = spaces.Dict({**entries, **extra})
        """One stream's PI observation space."""
        self._restart = np.zeros(num_envs, dtype=bool)

    def _split(self, obs: Any) -> tuple[NDArray[np.float64], dict[str, NDArray]]:
        """Samples and pass-through entries of (a batch of) ProprioObservation observations."""
        if isinstance(obs, Mapping):
            return np.asarray(obs[SAMPLE_KEY]), {k: np.asarray(obs[k]) for k in self.passthrough}
        return np.asarray(obs), {}

    def _observation(
        self, images: dict[str, NDArray[np.uint8]], samples: NDArray, extras: dict[str, NDArray]
    ) -> dict[str, NDArray]:
        obs: dict[str, NDArray] = dict(images)
        if self.config.include_proprio:
            obs[SAMPLE_KEY] = samples
        if self.contact_head is not None:
            head_inputs = images if self.contact_head.uses_pis else {WINDOW_KEY: self.pi_encoder.windows()}
            obs["contact"] = self.contact_head.predict(head_inputs)
        obs.update(extras)
        return obs

    def reset(self, obs: Any, mask: NDArray[np.bool_] | None = None) -> dict[str, NDArray]:
        """Restart the histories (those in ``mask`` only, if given) from the batch of observations ``obs``."""
        samples, extras = self._split(obs)
        mask = None if mask is None else np.asarray(mask, dtype=bool)
        images = self.pi_encoder.reset(samples, mask)
        self._restart[slice(None) if mask is None else mask] = False
        return self._observation(images, samples, extras)

    def step(
        self, obs: Any, done: NDArray[np.bool_], final_obs: Sequence[Any] | None = None
    ) -> tuple[dict[str, NDArray], dict[int, dict[str, NDArray]]]:
        """Append one step's batch of observations; restart the streams whose episodes ended.

        Args:
            obs: The step's batch of observations.
            done: Which episodes ended on this step (terminated or truncated).
            final_obs: In ``SAME_STEP`` mode, the ended episodes' last observations, indexed by stream.

        Returns:
            The batched PI observation, and the final PI observation of every ended episode by stream
            (``SAME_STEP`` mode only; empty otherwise).

        Example:
            >>> import gymnasium as gym, pi_gym
            >>> env = pi_gym.ProprioObservation(gym.make("Ant-v5"))
            >>> encoder = BatchEncoder(env.observation_space, env.layout, env.bounds, 1)
            >>> _ = encoder.reset(env.reset(seed=0)[0][None])
            >>> obs, finals = encoder.step(env.step(env.action_space.sample())[0][None], np.zeros(1, bool))
            >>> obs["foot_vel"].shape, finals
            ((1, 3, 40, 40), {})
        """
        samples, extras = self._split(obs)
        done = np.asarray(done, dtype=bool)
        finals: dict[int, dict[str, NDArray]] = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            images = self.pi_encoder.push(samples, reset_mask=self._restart.copy())
            self._restart[:] = done
        elif self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            if final_obs is None:
                raise ValueError("same-step autoreset needs the ended episodes' final observations")
            last, last_extras = samples.copy(), {k: v.copy() for k, v in extras.items()}
            for i in np.flatnonzero(done):
                last[i], extra = self._split(final_obs[i])
                for k, v in extra.items():
                    last_extras[k][i] = v
            final = self._observation(self.pi_encoder.push(last), last, last_extras)
            finals = {int(i): {k: v[i].copy() for k, v in final.items()} for i in np.flatnonzero(done)}
            images = self.pi_encoder.reset(samples, mask=done)
        else:
            images = self.pi_encoder.push(samples)
        return self._observation(images, samples, extras), finals
