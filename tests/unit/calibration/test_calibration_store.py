"""Writing calibration files: atomic, diffed, previous kept, invalid data never written."""

from __future__ import annotations

import dataclasses

import pytest

from calibration.store import previous_path, with_section, write_calibration
from hal.calibration import (
    CalibrationFile,
    JointCalibration,
    JointsSection,
    load_calibration,
)
from typedconfig import ConfigError

DATE = "2025-01-31T12:00:00+00:00"


def _cal(offset: float) -> CalibrationFile:
    joints = JointsSection("test", DATE, {"spine_1": JointCalibration(offset, 1)})
    return CalibrationFile(robot_id="salamander", date=DATE, joints=joints)


def test_first_write_creates_the_file_with_no_backup(tmp_path):
    path = tmp_path / "robots" / "salamander.yaml"
    result = write_calibration(path, _cal(0.01))
    assert result.backup is None
    assert load_calibration(path) == _cal(0.01)
    assert "+    spine_1" in result.diff


def test_a_rewrite_keeps_the_previous_file_and_prints_the_diff(tmp_path):
    path = tmp_path / "salamander.yaml"
    write_calibration(path, _cal(0.01))
    result = write_calibration(path, _cal(0.02))
    assert result.backup == previous_path(path)
    assert load_calibration(result.backup) == _cal(0.01)
    assert load_calibration(path) == _cal(0.02)
    assert "-    spine_1: {offset_rad: 0.01" in result.diff
    assert "+    spine_1: {offset_rad: 0.02" in result.diff


def test_no_temporary_file_is_left_behind(tmp_path):
    path = tmp_path / "salamander.yaml"
    write_calibration(path, _cal(0.01))
    write_calibration(path, _cal(0.02))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["salamander.yaml", "salamander.yaml.prev"]


def test_data_that_would_not_load_is_refused_and_the_old_file_kept(tmp_path):
    path = tmp_path / "salamander.yaml"
    write_calibration(path, _cal(0.01))
    before = path.read_text()
    bad = dataclasses.replace(
        _cal(0.0), joints=JointsSection("test", DATE, {"no_such_joint": JointCalibration(0.0, 1)})
    )
    with pytest.raises(ConfigError, match="no_such_joint"):
        write_calibration(path, bad, joint_names=("spine_1",))
    assert path.read_text() == before
    assert not previous_path(path).exists()


def test_with_section_keeps_other_sections_and_refuses_another_robot():
    cal = _cal(0.01)
    section = JointsSection("p", DATE, {"spine_2": JointCalibration(0.02, 1)})
    new = with_section(cal, "salamander", "joints", section)
    assert new.joints is section
    with pytest.raises(ValueError, match="is for robot"):
        with_section(cal, "other", "joints", section)
