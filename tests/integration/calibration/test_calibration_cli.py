"""`salamander calibrate ... --sim`: prints a diff, writes atomically, keeps the previous file."""

from __future__ import annotations

import json

import pytest

from calibration.store import previous_path
from hal.calibration import load_calibration
from hal.robot import load_robot
from salamander.cli import main


def test_joints_run_writes_the_file_and_a_second_run_keeps_the_previous(tmp_path, capsys):
    out = tmp_path / "salamander.yaml"
    inject = json.dumps({"offsets": {"LF_yaw": -0.08}, "directions": {"RF_twist": -1}})
    assert (
        main(
            ["calibrate", "joints", "--sim", "--out", str(out), "--yes", "--inject-offsets", inject]
        )
        == 0
    )
    first = out.read_text()
    cal = load_calibration(out, load_robot().joint_names)
    assert cal.joints.joints["LF_yaw"].offset_rad == pytest.approx(-0.08, abs=1e-6)
    assert cal.joints.joints["RF_twist"].direction == -1
    assert main(["calibrate", "joints", "--sim", "--out", str(out), "--yes"]) == 0
    printed = capsys.readouterr().out
    assert "-    LF_yaw: {offset_rad: -0.08" in printed
    assert previous_path(out).read_text() == first


def test_injection_from_a_file_is_accepted(tmp_path):
    spec = tmp_path / "inject.yaml"
    spec.write_text("offsets: {spine_3: 0.04}\n")
    out = tmp_path / "cal.yaml"
    assert (
        main(
            [
                "calibrate",
                "joints",
                "--sim",
                "--out",
                str(out),
                "--yes",
                "--inject-offsets",
                str(spec),
            ]
        )
        == 0
    )
    assert load_calibration(out).joints.joints["spine_3"].offset_rad == pytest.approx(0.04)


def test_a_refused_result_leaves_the_old_file_untouched(tmp_path, capsys):
    out = tmp_path / "salamander.yaml"
    assert main(["calibrate", "joints", "--sim", "--out", str(out), "--yes"]) == 0
    before = out.read_text()
    inject = json.dumps({"offsets": {"spine_1": 0.5}})  # 29 deg: beyond the 20 deg guard
    assert (
        main(
            ["calibrate", "joints", "--sim", "--out", str(out), "--yes", "--inject-offsets", inject]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "refused: joint spine_1: zero offset" in err and "was not changed" in err
    assert out.read_text() == before
    assert not previous_path(out).exists()


def test_dry_run_writes_nothing(tmp_path):
    out = tmp_path / "salamander.yaml"
    assert main(["calibrate", "joints", "--sim", "--out", str(out), "--dry-run"]) == 0
    assert not out.exists()


def test_without_yes_and_without_a_terminal_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    out = tmp_path / "salamander.yaml"
    assert main(["calibrate", "joints", "--sim", "--out", str(out)]) == 1
    assert not out.exists()


def test_a_broken_calibration_file_is_reported_with_file_and_key(tmp_path, capsys):
    out = tmp_path / "salamander.yaml"
    out.write_text("robot_id: salamander\ndate: '2025-01-01T00:00:00'\ncolour: blue\n")
    assert main(["calibrate", "joints", "--sim", "--out", str(out), "--yes"]) == 2
    assert f"{out}: colour: unknown key" in capsys.readouterr().err


@pytest.mark.parametrize("procedure", ["joints", "mocap", "turning"])
def test_each_procedure_has_a_complete_help(procedure, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", procedure, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--robot", "--sim", "--out", "--yes", "--dry-run"):
        assert flag in text
