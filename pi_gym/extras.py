"""Optional dependencies (pyproject extras), imported where a feature needs one, with an error that says how.

Example:
    >>> require("json", "viz", "reading JSON").__name__
    'json'
"""

from __future__ import annotations

import importlib
from types import ModuleType


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the pi-gym extra that installs it."""


def require(module: str, extra: str, purpose: str) -> ModuleType:
    """Import ``module`` for ``purpose``, or raise :class:`MissingExtraError` naming the extra to install.

    Args:
        module: The module to import (e.g. ``"ray"``, ``"matplotlib.pyplot"``).
        extra: The pi-gym extra whose install brings it (``pyproject.toml``'s optional dependencies).
        purpose: What needs it, as the error's subject (e.g. ``"the Ray backend"``).

    Raises:
        MissingExtraError: If ``module`` cannot be imported.
    """
    try:
        return importlib.import_module(module)
    except ImportError as err:
        package = module.split(".")[0]
        raise MissingExtraError(
            f"{purpose} needs {package}, which is not installed here ({err}): pip install 'pi-gym[{extra}]'"
        ) from err
