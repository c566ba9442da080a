"""Checking keyword arguments a user passes through to another callable (controller settings, SB3 kwargs)."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any


def check_keywords(
    target: Callable[..., Any], keywords: Mapping[str, Any], *, what: str, positional: int = 0
) -> None:
    """Raise a ``ValueError`` now if ``target(<positional args>, **keywords)`` would refuse the keywords.

    Args:
        target: The function or class that will receive the keywords.
        keywords: The keyword arguments a user gave for it.
        what: What they are, for the message (e.g. ``"--controller-settings of reference"``).
        positional: How many positional arguments the caller passes before them.

    Example:
        >>> def controller(env, gait="trot", step_height=0.08): ...
        >>> check_keywords(controller, {"step_height": 0.05}, what="settings", positional=1)
        >>> check_keywords(controller, {"mu": 0.4}, what="settings", positional=1)
        Traceback (most recent call last):
        ...
        ValueError: settings: unexpected keyword argument 'mu'; accepted: gait, step_height
    """
    signature = inspect.signature(target)
    try:
        signature.bind(*([None] * positional), **keywords)
    except TypeError as err:
        params = list(signature.parameters.values())[positional:]
        accepted = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        message = str(err).replace("got an ", "").replace("an unexpected", "unexpected")
        raise ValueError(f"{what}: {message}; accepted: {', '.join(accepted)}") from None
