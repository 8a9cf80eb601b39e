"""The onboard CLI hands a bus driver the robot's joint calibration file (calibration is data)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from hal.robot import load_robot
from onboard.config import DriverConfig, load_onboard_config
from salamander.commands.onboard import _with_calibration
from typedconfig import ConfigError

SHIPPED = Path(__file__).resolve().parents[3] / "calibration" / "robots" / "salamander.yaml"


def bus_config(name: str = "can"):
    return dataclasses.replace(load_onboard_config(), driver=DriverConfig(name=name))


def test_a_bus_driver_gets_the_offsets_and_directions_of_the_file(tmp_path: Path) -> None:
    text = SHIPPED.read_text().replace(
        "spine_1: {offset_rad: 0.0, direction: 1}", "spine_1: {offset_rad: 0.05, direction: -1}"
    )
    file = tmp_path / "cal.yaml"
    file.write_text(text)
    cfg = _with_calibration(bus_config(), load_robot(), str(file))
    assert cfg.driver.kwargs["calibration"]["spine_1"] == {"direction": -1, "offset": 0.05}


def test_the_simulated_robot_gets_no_servo_calibration() -> None:
    cfg = _with_calibration(bus_config("mujoco"), load_robot(), None)
    assert "calibration" not in cfg.driver.kwargs


def test_a_missing_calibration_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="calibration file not found"):
        _with_calibration(bus_config(), load_robot(), str(tmp_path / "none.yaml"))


def test_a_calibration_file_with_an_unknown_joint_is_refused(tmp_path: Path) -> None:
    file = tmp_path / "cal.yaml"
    file.write_text(SHIPPED.read_text().replace("spine_1:", "spine_9:"))
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "salamander",
            "onboard",
            "--driver",
            "can",
            "--calibration",
            str(file),
            "--seconds",
            "0.1",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert str(file) in out.stderr and "spine_9" in out.stderr
