"""Settings for the whole test session."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import gymnasium as gym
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


class StoppingAnt(gym.Wrapper):
    """Ant-v5 that raises after ``stop_at`` steps of all its instances together: a run killed mid-training."""

    steps = 0
    stop_at: int | None = None

    def step(self, action):
        type(self).steps += 1
        if self.stop_at is not None and self.steps > self.stop_at:
            raise RuntimeError("stopped")
        return super().step(action)


gym.register("test/StoppingAnt-v0", entry_point=lambda **kw: StoppingAnt(gym.make("Ant-v5", **kw)))


@pytest.fixture
def stopping_ant() -> Iterator[type[StoppingAnt]]:
    """:class:`StoppingAnt` (``test/StoppingAnt-v0``) with its step count at 0, never left armed."""
    StoppingAnt.steps, StoppingAnt.stop_at = 0, None
    yield StoppingAnt
    StoppingAnt.stop_at = None
