"""The ``pi-gym`` command as a user runs it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from pi_gym import Bounds
from pi_gym.cli import main


def test_view_writes_a_png_and_a_gif(tmp_path):
    main(["view", "Ant-v5", "--steps", "6", "--out", str(tmp_path / "ant.png")])
    main(["view", "pi_gym/PI-GymQuadruped-go1-v0", "--steps", "3", "--out", str(tmp_path / "go1.gif")])
    assert (tmp_path / "ant.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = (tmp_path / "go1.gif").read_bytes()
    assert gif[:6] == b"GIF89a" and gif.count(b"\x21\xf9\x04") == 3  # one graphic control block per frame


def test_view_rejects_an_unknown_format(tmp_path):
    with pytest.raises(ValueError, match=r"\.png or \.gif"):
        main(["view", "Ant-v5", "--steps", "2", "--out", str(tmp_path / "ant.jpg")])


def test_calibrate_writes_loadable_bounds(tmp_path):
    out = tmp_path / "ant.json"
    main(["calibrate", "Ant-v5", "--steps", "50", "--signals", "joint_vel,base_ang_vel", "--out", str(out)])
    bounds = Bounds.load(out)
    assert set(bounds.values) == {"joint_vel", "base_ang_vel"}
    assert bounds.meta["command"].startswith("pi-gym calibrate Ant-v5")


def test_console_script_is_installed():
    result = subprocess.run(
        [sys.executable, "-m", "pi_gym.cli", "--help"], capture_output=True, text=True, check=True
    )
    assert "view" in result.stdout and "calibrate" in result.stdout


def test_bad_steps_is_a_usage_error(tmp_path):
    with pytest.raises(SystemExit):
        main(["view", "Ant-v5", "--steps", "0", "--out", str(tmp_path / "x.png")])
