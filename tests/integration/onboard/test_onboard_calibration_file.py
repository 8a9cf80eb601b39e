"""The onboard reads the joint part of the robot's calibration file for a bus driver."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from hal.robot import load_robot
from onboard.config import DriverConfig, driver_kwargs, load_onboard_config
from typedconfig import ConfigError

SHIPPED = Path(__file__).resolve().parents[3] / "calibration" / "robots" / "salamander.yaml"


def bus_config(name: str = "can", calibration: str | None = None):
    cfg = load_onboard_config()
    return dataclasses.replace(cfg, driver=DriverConfig(name=name), calibration=calibration)


def test_a_bus_driver_gets_the_offsets_and_directions_of_the_file(tmp_path: Path) -> None:
    text = SHIPPED.read_text().replace(
        "spine_1: {offset_rad: 0.0, direction: 1}", "spine_1: {offset_rad: 0.05, direction: -1}"
    )
    file = tmp_path / "cal.yaml"
    file.write_text(text)
    kwargs = driver_kwargs(bus_config(calibration=str(file)), load_robot())
    assert kwargs["calibration"]["spine_1"] == {"direction": -1, "offset": 0.05}


def test_a_bus_driver_reads_the_robots_default_file_without_a_calibration_key() -> None:
    kwargs = driver_kwargs(bus_config(), load_robot())
    assert set(kwargs["calibration"]) == set(load_robot().joint_names)


def test_the_simulated_robot_gets_no_servo_calibration() -> None:
    assert "calibration" not in driver_kwargs(bus_config("mujoco"), load_robot())


def test_a_missing_calibration_file_is_named(tmp_path: Path) -> None:
    missing = str(tmp_path / "none.yaml")
    with pytest.raises(ConfigError, match="calibration file not found") as err:
        driver_kwargs(bus_config(calibration=missing), load_robot())
    assert missing in str(err.value)


def test_the_calibration_key_of_the_config_file_is_read(tmp_path: Path) -> None:
    conf = tmp_path / "onboard.yaml"
    conf.write_text(f"calibration: {tmp_path / 'cal.yaml'}\n")
    assert load_onboard_config(conf).calibration == str(tmp_path / "cal.yaml")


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


def test_a_calibration_in_the_driver_kwargs_says_to_use_the_calibration_key(tmp_path: Path) -> None:
    conf = tmp_path / "onboard.yaml"
    conf.write_text("driver: {name: can, kwargs: {calibration: {}}}\n")
    with pytest.raises(ConfigError, match=r"driver\.kwargs\.calibration: .*calibration key") as e:
        load_onboard_config(conf)
    assert str(conf) in str(e.value)
