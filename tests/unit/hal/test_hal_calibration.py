"""The calibration file schema: validated on load, errors name the file and the key."""

from __future__ import annotations

import pytest
import yaml

from calibration.store import to_dict, with_section
from hal.calibration import (
    CalibrationFile,
    JointCalibration,
    JointsSection,
    default_path,
    from_dict,
    load_calibration,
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


def test_with_section_keeps_other_sections_and_refuses_another_robot():
    cal = from_dict(_valid(), "mem")
    section = JointsSection("p", DATE, {"spine_2": JointCalibration(0.02, 1)})
    new = with_section(cal, "salamander", "joints", section)
    assert new.joints is section
    with pytest.raises(ValueError, match="is for robot"):
        with_section(cal, "other", "joints", section)


def test_the_committed_calibration_file_loads():
    robot = load_robot()
    cal = load_calibration(default_path(robot.robot_id), robot.joint_names)
    assert isinstance(cal, CalibrationFile)
    assert set(cal.joints.joints) == set(robot.joint_names)
    assert cal.turning is not None and len(cal.turning.rows) >= 4
