"""`salamander replay`: a simulated demo run's logged commands, replayed on the simulated robot,
reproduce its logged trunk path; bad logs are refused with exit 2."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.cli import salamander

pytestmark = pytest.mark.hil


def replay(*argv: str) -> subprocess.CompletedProcess[str]:
    return salamander("replay", *argv, timeout=300)


@pytest.mark.parametrize("side", ["offboard", "onboard"])
def test_replaying_a_simulated_demo_reproduces_its_path_within_2_cm_rms(
    demo_logs, side, tmp_path: Path
) -> None:
    plot = tmp_path / "replay.png"
    out = replay(str(demo_logs[side]), "--json", "--plot", str(plot))
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)
    assert m["time_base"] == "sim"
    assert m["commands"] > 50 and m["samples"] > 50
    assert m["logged_distance_m"] > 0.25  # the robot walked the 0.3 m path
    assert m["rms_difference_m"] < 0.02
    assert m["drift_per_m"] is not None and m["drift_per_m"] < 0.1
    assert abs(m["yaw_rate_difference_rad_s"]) < 0.05
    assert plot.stat().st_size > 0


def test_the_table_names_its_units(demo_logs) -> None:
    out = replay(str(demo_logs["offboard"]))
    assert out.returncode == 0, out.stderr
    for label, unit in (
        ("RMS difference", "cm"),
        ("drift", "cm/m"),
        ("yaw rate difference", "rad/s"),
        ("duration", "s"),
    ):
        assert any(
            line.strip().startswith(label) and line.strip().endswith(unit)
            for line in out.stdout.splitlines()
        ), label


def test_a_missing_log_exits_2_naming_it(tmp_path: Path) -> None:
    out = replay(str(tmp_path / "none.mcap"))
    assert out.returncode == 2
    assert "none.mcap" in out.stderr


def test_a_log_without_commands_exits_2_saying_what_is_missing(tmp_path: Path) -> None:
    from wire.telemetry import Recorder

    log = tmp_path / "empty.mcap"
    with Recorder(log) as rec:
        rec.write(
            "/mocap", {"x": 0.0, "y": 0.0, "z": 0.1, "quaternion": [1, 0, 0, 0], "t_capture": 1.0}
        )
    out = replay(str(log))
    assert out.returncode == 2
    assert "no /cmd records" in out.stderr
