"""One calibration file: the onboard reads its joint part, the offboard its mocap body offset."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from hal.robot import load_robot
from offboard.config import load_offboard_config, with_calibration
from offboard.mocap.base import MocapSample, PushConfig
from onboard.config import DriverConfig, driver_kwargs, load_onboard_config
from typedconfig import ConfigError

SHIPPED = Path(__file__).resolve().parents[3] / "calibration" / "robots" / "salamander.yaml"
TRANSLATION = [0.01, -0.02, 0.03]
QUATERNION = [0.9950041652780258, 0.0, 0.0, 0.09983341664682815]  # 0.2 rad about z


def _calibration(tmp_path: Path) -> Path:
    data = yaml.safe_load(SHIPPED.read_text())
    data["joints"]["joints"]["LF_knee"] = {"offset_rad": 0.04, "direction": -1}
    data["mocap"].update(translation=TRANSLATION, yaw_rad=0.2, quaternion=QUATERNION)
    file = tmp_path / "salamander.yaml"
    file.write_text(yaml.safe_dump(data, sort_keys=False))
    return file


def _offboard(tmp_path: Path, calibration: Path, mocap: dict) -> Path:
    file = tmp_path / "planner.yaml"
    body = {"calibration": str(calibration), "offboard": {"mocap": mocap}}
    file.write_text(yaml.safe_dump(body))
    return file


def test_one_file_gives_the_onboard_its_joint_offsets_and_the_offboard_its_body_offset(
    tmp_path: Path,
) -> None:
    cal = _calibration(tmp_path)
    onboard = dataclasses.replace(
        load_onboard_config(), driver=DriverConfig(name="can"), calibration=str(cal)
    )
    joints = driver_kwargs(onboard, load_robot())["calibration"]
    assert joints["LF_knee"] == {"direction": -1, "offset": 0.04}

    planner = _offboard(tmp_path, cal, {"source": "push", "push": {"body": "rb"}})
    cfg = with_calibration(load_offboard_config(planner), "salamander", str(planner))
    settings = cfg.offboard.mocap.settings
    assert isinstance(settings, PushConfig)
    assert settings.trunk_offset.translation == TRANSLATION
    assert settings.trunk_offset.quaternion == QUATERNION
    with cfg.offboard.mocap.make() as source:
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        source.push(MocapSample("rb", 0.0, 0.0, np.zeros(3), identity))
        np.testing.assert_allclose(source.latest().position, TRANSLATION)
        assert source.latest().yaw == pytest.approx(0.2)


def test_the_simulators_trunk_stream_gets_no_body_offset(tmp_path: Path) -> None:
    cal = _calibration(tmp_path)
    planner = _offboard(tmp_path, cal, {"source": "sim"})
    cfg = with_calibration(load_offboard_config(planner), "salamander", str(planner))
    assert cfg.offboard.mocap.settings is None


def test_an_offset_in_the_mocap_settings_as_well_is_refused(tmp_path: Path) -> None:
    cal = _calibration(tmp_path)
    mocap = {"source": "push", "push": {"trunk_offset": {"translation": [0.0, 0.0, 0.1]}}}
    planner = _offboard(tmp_path, cal, mocap)
    with pytest.raises(ConfigError, match=r"offboard\.mocap\.push\.trunk_offset: .*remove it"):
        with_calibration(load_offboard_config(planner), "salamander", str(planner))


def test_a_bad_mocap_section_names_the_calibration_file_and_the_key(tmp_path: Path) -> None:
    cal = _calibration(tmp_path)
    cal.write_text(cal.read_text().replace("yaw_spread_rad:", "yaw_sprad_rad:"))
    planner = _offboard(tmp_path, cal, {"source": "push"})
    with pytest.raises(ConfigError, match=r"mocap\.yaw_sprad_rad: unknown key") as err:
        with_calibration(load_offboard_config(planner), "salamander", str(planner))
    assert str(cal) in str(err.value)


def test_a_bad_joint_offset_names_the_calibration_file_and_the_key(tmp_path: Path) -> None:
    cal = _calibration(tmp_path)
    cal.write_text(cal.read_text().replace("offset_rad: 0.04", "offset_rad: 4.0"))
    onboard = dataclasses.replace(
        load_onboard_config(), driver=DriverConfig(name="can"), calibration=str(cal)
    )
    with pytest.raises(ConfigError, match=r"joints\.joints\.LF_knee\.offset_rad: 4.0 is out") as e:
        driver_kwargs(onboard, load_robot())
    assert str(cal) in str(e.value)


def test_a_file_of_another_robot_is_refused(tmp_path: Path) -> None:
    cal = _calibration(tmp_path)
    cal.write_text(cal.read_text().replace("robot_id: salamander", "robot_id: newt"))
    planner = _offboard(tmp_path, cal, {"source": "push"})
    with pytest.raises(ConfigError, match=r"robot_id: the file calibrates robot 'newt'"):
        with_calibration(load_offboard_config(planner), "salamander", str(planner))
