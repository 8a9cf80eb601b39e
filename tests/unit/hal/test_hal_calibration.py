"""The calibration file's schema and reader: validated on load, errors name the file and the key."""

from __future__ import annotations

import pytest
import yaml

from calibration.store import to_dict
from hal.calibration import (
    CalibrationFile,
    JointCalibration,
    default_path,
    from_dict,
    joint_mapping,
    load_calibration,
    read_calibration,
)
from hal.robot import load_robot
from typedconfig import ConfigError

DATE = "2025-01-31T12:00:00+00:00"


def _file(tmp_path, data):
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _valid():
    return {
        "robot_id": "salamander",
        "date": DATE,
        "joints": {
            "procedure": "test",
            "date": DATE,
            "joints": {"spine_1": {"offset_rad": 0.01, "direction": -1}},
        },
    }


def test_a_valid_file_round_trips_through_to_dict():
    cal = from_dict(_valid(), "mem")
    assert from_dict(to_dict(cal), "mem") == cal
    assert cal.joints.joints["spine_1"] == JointCalibration(0.01, -1)


def test_unknown_key_names_the_file_and_the_dotted_key(tmp_path):
    data = _valid()
    data["joints"]["joints"]["spine_1"]["offset_deg"] = 1.0
    p = _file(tmp_path, data)
    with pytest.raises(ConfigError) as err:
        load_calibration(p)
    assert err.value.source == str(p)
    assert err.value.key == "joints.joints.spine_1.offset_deg"
    assert "unknown key" in str(err.value)


def test_out_of_range_offset_names_the_key_and_the_range(tmp_path):
    data = _valid()
    data["joints"]["joints"]["spine_1"]["offset_rad"] = 2.0
    with pytest.raises(ConfigError, match=r"joints\.joints\.spine_1\.offset_rad.*allowed"):
        load_calibration(_file(tmp_path, data))


def test_direction_must_be_plus_or_minus_one():
    data = _valid()
    data["joints"]["joints"]["spine_1"]["direction"] = 0
    with pytest.raises(ConfigError, match="direction must be"):
        from_dict(data, "mem")


def test_a_date_that_is_not_iso_is_refused():
    data = _valid()
    data["date"] = "last tuesday"
    with pytest.raises(ConfigError, match="ISO 8601"):
        from_dict(data, "mem")


def test_joint_names_are_checked_against_the_robot():
    data = _valid()
    data["joints"]["joints"]["tail"] = {"offset_rad": 0.0, "direction": 1}
    with pytest.raises(ConfigError) as err:
        from_dict(data, "mem", load_robot().joint_names)
    assert err.value.key == "joints.joints.tail"


def test_mocap_quaternion_must_be_unit():
    data = _valid()
    data["mocap"] = {"procedure": "t", "date": DATE, "quaternion": [1.0, 0.5, 0.0, 0.0]}
    with pytest.raises(ConfigError, match="unit norm"):
        from_dict(data, "mem")


def test_the_committed_calibration_file_loads():
    robot = load_robot()
    cal = load_calibration(default_path(robot.robot_id), robot.joint_names)
    assert isinstance(cal, CalibrationFile)
    assert set(cal.joints.joints) == set(robot.joint_names)
    assert cal.turning is not None and len(cal.turning.rows) >= 4


def test_the_robots_default_file_is_read_when_no_path_is_given():
    robot = load_robot()
    cal = read_calibration(robot.robot_id, robot.joint_names)
    assert cal is not None and cal.robot_id == robot.robot_id


def test_a_robot_without_a_file_has_no_calibration():
    assert read_calibration("no-such-robot") is None


def test_an_explicit_file_must_exist_and_is_named(tmp_path):
    missing = tmp_path / "none.yaml"
    with pytest.raises(ConfigError, match="calibration file not found") as err:
        read_calibration("salamander", path=missing)
    assert str(missing) in str(err.value)


def test_the_joint_mapping_gives_a_driver_offset_and_direction_per_joint():
    data = _valid()
    data["joints"]["joints"] = {"spine_2": {"offset_rad": 0.02, "direction": -1}}
    assert joint_mapping(from_dict(data, "mem")) == {"spine_2": {"direction": -1, "offset": 0.02}}
    assert joint_mapping(None) == {}
