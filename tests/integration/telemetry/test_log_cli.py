"""`salamander log info` and the `--log` flag of the services, as real processes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli import salamander
from wire.telemetry import Recorder


def _cut_log(tmp_path: Path) -> Path:
    path = tmp_path / "run.mcap"
    with Recorder(path) as rec:
        for i in range(100):
            rec.write("/state", {"i": i}, t_ns=1_700_000_000_000_000_000 + i * 20_000_000)
        rec.write("/mode", {"mode": "WALK"}, t_ns=1_700_000_000_000_000_000)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) * 2 // 3])
    return path


def test_log_info_reads_a_cut_off_file_and_says_it_was_cut(tmp_path: Path) -> None:
    path = _cut_log(tmp_path)
    r = salamander("log", "info", str(path))
    assert r.returncode == 0, r.stderr
    assert "cut off (read up to the last flush)" in r.stdout
    assert "/state" in r.stdout


def test_log_info_json_lists_channels_counts_and_span(tmp_path: Path) -> None:
    r = salamander("log", "info", "--json", str(_cut_log(tmp_path)))
    out = json.loads(r.stdout)
    assert out["complete"] is False
    assert 30 < out["channels"]["/state"] < 100
    assert out["span_s"] == pytest.approx((out["channels"]["/state"] - 1) * 0.02)


def test_log_info_on_a_missing_file_exits_2_naming_it(tmp_path: Path) -> None:
    r = salamander("log", "info", str(tmp_path / "nope.mcap"))
    assert r.returncode == 2
    assert "nope.mcap" in r.stderr


@pytest.mark.parametrize(
    "argv",
    [
        ["onboard", "--driver", "mujoco", "--seconds", "1"],
        ["offboard", "--path", "straight", "--controller", "pi", "--seconds-max", "1"],
        ["demo"],
    ],
    ids=["onboard", "offboard", "demo"],
)
def test_an_unwritable_log_directory_exits_2_naming_it_before_starting(
    tmp_path: Path, argv: list[str]
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    r = salamander(*argv, "--log", str(blocker / "logs"))
    assert r.returncode == 2, r.stderr
    assert f"{blocker}/logs is not writable" in r.stderr
    assert "Traceback" not in r.stderr
    assert "ready" not in r.stdout
