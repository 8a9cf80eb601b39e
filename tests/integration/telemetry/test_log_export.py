"""`salamander log export FILE --csv DIR`: one CSV per JSON channel, nested fields flattened."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

from tests.cli import salamander
from wire.telemetry import Recorder


def export(*argv: str) -> subprocess.CompletedProcess[str]:
    return salamander("log", "export", *argv)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_each_channel_becomes_a_csv_with_flattened_columns(tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    with Recorder(log) as rec:
        for i in range(3):
            rec.write(
                "/state",
                {"mode": "WALK", "measured": [i, i + 1], "clock": {"offset_s": 0.5}},
                t_ns=10 + i,
            )
        rec.write("/cmd", {"left_m": 0.06, "stop": False}, t_ns=20)
    out = export(str(log), "--csv", str(tmp_path / "csv"))
    assert out.returncode == 0, out.stderr
    state = _rows(tmp_path / "csv" / "state.csv")
    assert list(state[0]) == ["log_time_ns", "mode", "measured.0", "measured.1", "clock.offset_s"]
    assert [r["measured.1"] for r in state] == ["1", "2", "3"]
    assert [r["log_time_ns"] for r in state] == ["10", "11", "12"]
    assert _rows(tmp_path / "csv" / "cmd.csv") == [
        {"log_time_ns": "20", "left_m": "0.06", "stop": "False"}
    ]


def test_channel_filters_what_is_written(tmp_path: Path) -> None:
    log = tmp_path / "run.mcap"
    with Recorder(log) as rec:
        rec.write("/state", {"a": 1})
        rec.write("/cmd", {"b": 2})
    out = export(str(log), "--csv", str(tmp_path / "csv"), "--channel", "/cmd")
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == ["cmd.csv"]


def test_the_foxglove_channels_of_a_demo_log_are_left_out(demo_logs, tmp_path: Path) -> None:
    out = export(str(demo_logs["offboard"]), "--csv", str(tmp_path / "csv"))
    assert out.returncode == 0, out.stderr
    names = {p.name for p in (tmp_path / "csv").iterdir()}
    assert {"cmd.csv", "mocap.csv", "state.csv"} <= names
    assert not names & {"tf.csv", "scene_path.csv", "log.csv"}


def test_a_file_that_is_not_a_log_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    out = export(str(bad), "--csv", str(tmp_path / "csv"))
    assert out.returncode == 2
    assert "bad.mcap" in out.stderr and "not an MCAP log" in out.stderr
