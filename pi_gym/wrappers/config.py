"""Every setting of the PI wrappers in one object: :class:`EncodingConfig`.

Each entry point (:class:`~pi_gym.PIObservation`, :class:`~pi_gym.PIVectorObservation`,
:func:`~pi_gym.make`, :func:`~pi_gym.make_vec`, :mod:`pi_gym.sb3`, :class:`~pi_gym.wrappers.BatchEncoder`)
takes one whole, as ``config=``, or its fields as keywords, which build one.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np

from ..arguments import is_number
from ..bounds import Bounds, BoundsLike
from ..encoding import NanPolicy
from ..morphology import Morphology
from ..signals import DEFAULT_SIGNALS, check_signals
from ..sources import ObservationSpec

if TYPE_CHECKING:
    from pathlib import Path

    from ..contact.head import ContactHead

EXTRACTION_FIELDS = ("signals", "morphology", "bounds", "source", "passthrough", "calibration_steps")
"""The fields that :class:`~pi_gym.ProprioObservation` takes: what the sub-environments of a batch share."""


def _is_int(value: Any, low: int) -> bool:
    """Whether ``value`` is an integer (not a bool) ``>= low``."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= low


def check_num_envs(num_envs: Any, name: str = "num_envs") -> int:
    """``num_envs`` as an int, checked before a vector env's maker builds anything.

    Raises:
        ValueError: Unless it is an integer >= 1, naming ``name`` and what came.

    Example:
        >>> check_num_envs(4), check_num_envs(np.int64(2))
        (4, 2)
    """
    if not _is_int(num_envs, 1):
        raise ValueError(f"{name} must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


@contextmanager
def closed_on_error(venv: Any) -> Iterator[None]:
    """Close ``venv`` (its worker processes, if it has any) where the block raises; the error goes on.

    Example:
        >>> import gymnasium as gym
        >>> venv = gym.make_vec("CartPole-v1", 2, vectorization_mode="sync")
        >>> try:
        ...     with closed_on_error(venv):
        ...         raise ValueError("bad settings")
        ... except ValueError:
        ...     venv.closed
        True
    """
    try:
        yield
    except Exception:
        venv.close()
        raise


def _frozen(value: Any) -> Any:
    """An array-like as nested tuples of its numbers, so that configs compare by value."""
    listed = np.asarray(value).tolist()
    return tuple(map(_frozen, listed)) if isinstance(listed, list) else listed


def _is_pair(value: Any) -> bool:
    """Whether ``value`` is two things, ``(lo, hi)``."""
    return hasattr(value, "__len__") and len(value) == 2


_CHECKS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "window": (lambda v: _is_int(v, 3), "an integer >= 3 (the jerk needs two differences)"),
    "signals": (lambda v: isinstance(v, Sequence) and not isinstance(v, str), "a sequence of signal names"),
    "include_proprio": (lambda v: isinstance(v, bool | np.bool_), "True or False"),
    "morphology": (lambda v: v is None or isinstance(v, Morphology), "None or a pi_gym.Morphology"),
    "bounds": (
        lambda v: (
            v is None or isinstance(v, Bounds) or (isinstance(v, Mapping) and all(map(_is_pair, v.values())))
        ),
        "None, a pi_gym.Bounds or a mapping {signal: (lo, hi)}",
    ),
    "source": (
        lambda v: v is None or (isinstance(v, Mapping) and all(map(_is_pair, v.values()))),
        "None or a mapping {signal: (key, indices)}",
    ),
    "passthrough": (
        lambda v: v is None or (isinstance(v, Sequence) and all(isinstance(k, str) for k in v)),
        "None or a sequence of observation keys",
    ),
    "nan_policy": (lambda v: v in ("raise", "hold"), "'raise' or 'hold'"),
    "alpha": (lambda v: is_number(v, 0), "a finite number > 0"),
    "margin": (lambda v: is_number(v, 0, inclusive=True), "a finite number >= 0"),
    "calibration_steps": (lambda v: _is_int(v, 2), "an integer >= 2"),
    "contact_head": (
        lambda v: v is None or isinstance(v, str | os.PathLike) or callable(getattr(v, "predict", None)),
        "None, a head's name, its directory or a pi_gym.contact.ContactHead",
    ),
}
"""Per field: whether a value is accepted, and what is, for the error message."""


@dataclasses.dataclass(frozen=True)
class EncodingConfig:
    """The settings of the PI wrappers: which signals, how they are extracted, how they are encoded.

    Every entry point takes one whole (``config=``), or its fields as keywords, which build one; giving both
    is a ``ValueError``. The extraction fields (:data:`EXTRACTION_FIELDS`) are what each sub-environment's
    :class:`~pi_gym.ProprioObservation` takes; a wrapper's :attr:`config` holds them as resolved on its env
    (bounds, morphology and pass-through entries found), so that it rebuilds the same observations. Values
    are checked here; numbers become Python numbers, sequences tuples and arrays nested tuples, so configs
    compare by value. They are not hashable (bounds, source and a head are not).

    Example:
        >>> import gymnasium as gym, pi_gym
        >>> config = pi_gym.EncodingConfig(window=5, include_proprio=True)
        >>> env = pi_gym.PIObservation(gym.make("Ant-v5"), config=config)
        >>> env.observation_space["joint_pos"].shape, config.replace(window=8).window
        ((3, 20, 20), 8)
    """

    __hash__ = None  # type: ignore[assignment]  # the same for every config, not only some

    window: int = 10
    """Steps per PI, ``w >= 3``; a leg image is ``(3, rows*2w, cols*2w)``, a trunk one ``(3, 2w, 2w)``."""
    signals: tuple[str, ...] = DEFAULT_SIGNALS
    """Signal names (see :data:`pi_gym.signals.SIGNALS`), in sample order; the default is the paper's six."""
    include_proprio: bool = False
    """Also return the raw sample vector under ``"proprio"``."""
    morphology: Morphology | None = None
    """Legs and grid; discovered from the MuJoCo model when None."""
    bounds: BoundsLike | Bounds | None = None
    """Global bounds per signal, ``{signal: (lo, hi)}`` or a :class:`~pi_gym.Bounds`; the rest come from the
    model, pi-gym's presets or a calibration rollout (with a contact head of PIs: its bounds)."""
    source: ObservationSpec | None = None
    """Read the signals from the env's observation, ``{signal: (key, indices)}``, not its MuJoCo state."""
    passthrough: tuple[str, ...] | None = None
    """Entries of the env's ``Dict`` observation kept as they are, e.g. ``("command", "last_action")``.
    None: for pi-gym's own envs those that are not proprioception, none for other envs; ``()``: none."""
    nan_policy: NanPolicy = "raise"
    """``"raise"`` (a NaN or inf raises ``ValueError`` naming the signal) or ``"hold"`` (reuse that signal's
    last finite value)."""
    alpha: float = 1.0
    """Spike-gate sensitivity."""
    margin: float = 0.05
    """Local-range widening."""
    calibration_steps: int = 2000
    """Length of the calibration rollout for signals no other source bounds."""
    contact_head: str | Path | ContactHead | None = None
    """A pretrained contact head whose per-foot contact probabilities are added under ``"contact"``: its
    name (e.g. ``"b2"``), a directory written by ``pi-gym train-contact``, or a
    :class:`~pi_gym.contact.ContactHead`. A head of PIs needs the PIs it was trained on (signals, legs,
    window, bounds, sample rate), a head of raw windows (e.g. ``"b2-mlp"``) the same signals, legs, window
    and rate; else ``ValueError``."""

    def __post_init__(self) -> None:
        for name, (accepts, accepted) in _CHECKS.items():
            if not accepts(value := getattr(self, name)):
                raise ValueError(f"{name} must be {accepted}, got {value!r}")
        normalized = {
            "window": int(self.window),
            "signals": check_signals(self.signals),
            "include_proprio": bool(self.include_proprio),
            "alpha": float(self.alpha),
            "margin": float(self.margin),
            "calibration_steps": int(self.calibration_steps),
        }
        if self.passthrough is not None:
            passthrough = self.passthrough
            normalized["passthrough"] = (passthrough,) if isinstance(passthrough, str) else tuple(passthrough)
        if self.source is not None:
            normalized["source"] = {s: (key, _frozen(index)) for s, (key, index) in self.source.items()}
        if isinstance(self.bounds, Mapping):
            normalized["bounds"] = {s: (_frozen(lo), _frozen(hi)) for s, (lo, hi) in self.bounds.items()}
        for name, value in normalized.items():
            object.__setattr__(self, name, value)

    @classmethod
    def build(cls, config: EncodingConfig | None = None, /, **settings: Any) -> EncodingConfig:
        """``config`` whole, or one built from ``settings``: how every entry point reads its arguments.

        Raises:
            TypeError: On a keyword that is no field, naming the fields, or a ``config`` of another type.
            ValueError: If both ``config`` and keywords are given.

        Example:
            >>> EncodingConfig.build(window=5) == EncodingConfig.build(EncodingConfig(window=5))
            True
        """
        unknown = sorted(settings.keys() - _DEFAULTS.keys())
        if unknown:
            raise TypeError(f"unknown settings {unknown}; the settings are {list(_DEFAULTS)}")
        if config is None:
            return cls(**settings)
        if not isinstance(config, EncodingConfig):
            raise TypeError(f"config must be a pi_gym.EncodingConfig, got {type(config).__name__}")
        if settings:
            raise ValueError(
                f"got config= and the settings {sorted(settings)} as keywords: give one, e.g. "
                f"config.replace({', '.join(f'{k}=...' for k in sorted(settings))})"
            )
        return config

    def replace(self, **changes: Any) -> EncodingConfig:
        """A copy with ``changes``, checked again.

        Example:
            >>> EncodingConfig().replace(window=5).window
            5
        """
        return dataclasses.replace(self, **changes)

    @property
    def extraction(self) -> dict[str, Any]:
        """The extraction fields as keywords of :class:`~pi_gym.ProprioObservation`.

        Example:
            >>> sorted(EncodingConfig(bounds={"joint_vel": (-30, 30)}).extraction)[:3]
            ['bounds', 'calibration_steps', 'morphology']
        """
        return {name: getattr(self, name) for name in EXTRACTION_FIELDS}

    def adopt(self, given: EncodingConfig, resolved: EncodingConfig, where: str) -> EncodingConfig:
        """This config with the extraction fields of an env that already extracts proprioception.

        Args:
            given: The settings that env's :class:`~pi_gym.ProprioObservation` was given.
            resolved: Its :attr:`~pi_gym.ProprioObservation.config`, with what it found on the env.
            where: What that env is, for the error message, e.g. ``"the env"``.

        Raises:
            ValueError: If an extraction field set here (not at its default) is neither ``given``'s nor
                ``resolved``'s, naming each with both values.

        Example:
            >>> import gymnasium as gym, pi_gym
            >>> proprio = pi_gym.ProprioObservation(gym.make("Ant-v5"), signals=("joint_pos",))
            >>> EncodingConfig(window=5).adopt(proprio.given_config, proprio.config, "the env").signals
            ('joint_pos',)
        """
        differ = {
            name: (getattr(self, name), getattr(given, name))
            for name in EXTRACTION_FIELDS
            if getattr(self, name) not in (_DEFAULTS[name], getattr(given, name), getattr(resolved, name))
        }
        if differ:
            settings = "; ".join(
                f"{name}: {mine!r} here, "
                + ("unset there (found on its env)" if theirs is None else f"{theirs!r} there")
                for name, (mine, theirs) in differ.items()
            )
            raise ValueError(
                f"{where} already extracts proprioception with its pi_gym.ProprioObservation's settings: "
                + settings
            )
        return self.replace(**resolved.extraction)


_DEFAULTS = {f.name: f.default for f in dataclasses.fields(EncodingConfig)}
