"""Stable-Baselines3 policies on PI observations.

``PIPolicy`` (PPO, A2C) and ``PISACPolicy`` (SAC) are SB3's multi-input policies with :class:`PIExtractor`
as their features extractor; importing this module also registers the name ``"PIPolicy"`` with PPO, A2C and
SAC, so ``PPO("PIPolicy", env)`` and ``SAC("PIPolicy", env)`` work. ``policy_kwargs`` set the widths, e.g.
``{"features_extractor_kwargs": {"features_dim": 128, "contact_head": "b2"}, "net_arch": [128, 128]}``.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3 import A2C, PPO, SAC
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.sac.policies import MultiInputPolicy as SACMultiInputPolicy

from .extractors import ENCODERS, PatchEncoder, PIExtractor


class PIPolicy(MultiInputActorCriticPolicy):
    """Actor-critic policy (PPO, A2C) on PI observations: :class:`PIExtractor` features.

    Example:
        >>> from stable_baselines3 import PPO
        >>> from pi_gym.sb3 import make_sb3_vec_env
        >>> model = PPO(PIPolicy, make_sb3_vec_env("Ant-v5", 2), n_steps=64, batch_size=64)
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", PIExtractor)
        super().__init__(*args, **kwargs)


class PISACPolicy(SACMultiInputPolicy):
    """SAC policy on PI observations: :class:`PIExtractor` features (shared by actor and critics' inputs)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", PIExtractor)
        super().__init__(*args, **kwargs)


for _algo, _policy in ((PPO, PIPolicy), (A2C, PIPolicy), (SAC, PISACPolicy)):
    _algo.policy_aliases = {**_algo.policy_aliases, "PIPolicy": _policy}

__all__ = ["ENCODERS", "PIExtractor", "PIPolicy", "PISACPolicy", "PatchEncoder"]
