"""Settings for the whole test session."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import mujoco
import pytest


@pytest.fixture(autouse=True, scope="session")
def _sb3_logger_folders_in_pytests_tmp(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Keep SB3's logger folders out of the system's temporary folder.

    Every ``learn`` without a log path makes an empty ``$TMPDIR/SB3-<date and time>`` folder; the test session
    and the scripts it runs (which inherit the variable) put them in one folder of pytest's instead.
    """
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))
        yield


@pytest.fixture(autouse=True, scope="session")
def _mujoco_warnings_as_python_warnings() -> Iterator[None]:
    """MuJoCo's warnings (a deprecated attribute of a third-party model, ...) in pytest's warning summary.

    Without a handler MuJoCo appends them to ``MUJOCO_LOG.TXT`` in the working directory: the checkout.
    """
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: warnings.warn(f"MuJoCo: {message}", stacklevel=1))
    yield
    mujoco.set_mju_user_warning(previous)
