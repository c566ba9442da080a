"""Stable-Baselines3 policies on PI observations.

``PIPolicy`` (PPO, A2C) and ``PISACPolicy`` (SAC) are SB3's multi-input policies with :class:`PIExtractor`
as their features extractor; importing this module also registers the name ``"PIPolicy"`` with PPO, A2C and
SAC, so ``PPO("PIPolicy", env)`` and ``SAC("PIPolicy", env)`` work. With SAC, :class:`PIReplayBuffer`
(``replay_buffer_class=PIReplayBuffer``) stores each PI observation once. ``policy_kwargs`` set the
widths, e.g. ``{"features_extractor_kwargs": {"features_dim": 128}, "net_arch": [128, 128]}``.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3 import A2C, PPO, SAC
from stable_baselines3.common.policies import ActorCriticPolicy, MultiInputActorCriticPolicy
from stable_baselines3.sac.policies import MultiInputPolicy as SACMultiInputPolicy

from .buffers import PIReplayBuffer, transition_bytes
from .extractors import ENCODERS, PatchEncoder, PIExtractor, TemporalCNN


def _pi_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """SB3 policy arguments with :class:`PIExtractor` as the default extractor, scaling the pixels itself.

    SB3 divides every image by 255 after checking, key by key and call by call, that it is an image; the
    extractor scales them in its first layer's weights instead (``image_scale``), for the same result.
    """
    kwargs = {"features_extractor_class": PIExtractor, **kwargs}
    if issubclass(kwargs["features_extractor_class"], PIExtractor) and "normalize_images" not in kwargs:
        kwargs["normalize_images"] = False
        kwargs["features_extractor_kwargs"] = {
            "image_scale": 1 / 255,
            **(kwargs.get("features_extractor_kwargs") or {}),
        }
    return kwargs


class PIPolicy(MultiInputActorCriticPolicy):
    """Actor-critic policy (PPO, A2C) on PI observations: :class:`PIExtractor` features.

    SAC needs an actor and critics of its own: pass it :class:`PISACPolicy` (or the name ``"PIPolicy"``);
    given this class, SAC stops with an ``AttributeError`` that says so (on the ``actor`` it reads first).

    Example:
        >>> from stable_baselines3 import PPO
        >>> from pi_gym.sb3 import make_sb3_vec_env
        >>> model = PPO(PIPolicy, make_sb3_vec_env("Ant-v5", 2), n_steps=64, batch_size=64)
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **_pi_kwargs(kwargs))

    def __getattr__(self, name: str) -> Any:
        if name == "actor":  # what SAC reads first from its policy; an actor-critic policy has none
            raise AttributeError(
                "PIPolicy is an actor-critic policy for PPO and A2C; SAC needs PISACPolicy: "
                "SAC(PISACPolicy, env) or SAC('PIPolicy', env)"
            )
        return super().__getattr__(name)


class PISACPolicy(SACMultiInputPolicy):
    """SAC policy on PI observations: a :class:`PIExtractor` for the actor and one for the critics.

    As SB3's SAC policies (``share_features_extractor=False``); ``"PIPolicy"`` names it for SAC.

    Example:
        >>> from stable_baselines3 import SAC
        >>> from pi_gym.policies.buffers import PIReplayBuffer
        >>> from pi_gym.sb3 import make_sb3_vec_env
        >>> model = SAC("PIPolicy", make_sb3_vec_env("Ant-v5", 1), buffer_size=100,
        ...             replay_buffer_class=PIReplayBuffer)
        >>> type(model.policy).__name__
        'PISACPolicy'
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **_pi_kwargs(kwargs))


class TemporalCNNPolicy(ActorCriticPolicy):
    """Actor-critic policy (PPO, A2C) on a window of stacked vectors: :class:`TemporalCNN` features.

    Works on a ``Box`` or a ``Dict`` of ``Box``es (SB3's ``ActorCriticPolicy`` and ``MultiInputPolicy`` differ
    only in their default extractor). ``features_extractor_kwargs`` must name the ``window``.

    Example:
        >>> from stable_baselines3 import PPO
        >>> from stable_baselines3.common.env_util import make_vec_env
        >>> from stable_baselines3.common.vec_env import VecFrameStack
        >>> env = VecFrameStack(make_vec_env("Pendulum-v1", 2), 10)
        >>> kwargs = {"features_extractor_kwargs": {"window": 10}}
        >>> model = PPO(TemporalCNNPolicy, env, n_steps=64, policy_kwargs=kwargs)
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{"features_extractor_class": TemporalCNN, **kwargs})


for _algo, _policy in ((PPO, PIPolicy), (A2C, PIPolicy), (SAC, PISACPolicy)):
    _algo.policy_aliases = {**_algo.policy_aliases, "PIPolicy": _policy}

__all__ = [
    "ENCODERS", "PIExtractor", "PIPolicy", "PIReplayBuffer", "PISACPolicy", "PatchEncoder", "TemporalCNN",
    "TemporalCNNPolicy", "transition_bytes",
]  # fmt: skip
