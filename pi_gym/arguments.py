"""Checking what a user passes: keyword arguments for another callable, and numbers.

:func:`check_keywords` checks settings passed through (a controller's, SB3's kwargs); :func:`is_number` a
number read from settings or a file.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np


def is_number(value: Any, low: float, *, inclusive: bool = False) -> bool:
    """Whether ``value`` is a finite real number (not a bool) above ``low``, or equal to it if ``inclusive``.

    Example:
        >>> is_number(0.5, 0), is_number(0, 0), is_number(0, 0, inclusive=True), is_number(True, 0)
        (True, False, True, False)
        >>> is_number(float("inf"), 0), is_number("1", 0), is_number(np.float32(2), 1), is_number(10**400, 0)
        (False, False, True, False)
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return False
    try:
        return bool(np.isfinite(value) and (value >= low if inclusive else value > low))
    except (TypeError, OverflowError):  # an int beyond a float's range
        return False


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
