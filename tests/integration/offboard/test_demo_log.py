"""`salamander demo` end to end on a short path: metrics, counters, plot, and readable MCAP logs."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from wire.telemetry import read_log

pytestmark = [pytest.mark.hil, pytest.mark.slow]

# Every message kind the offboard log must hold: poses (raw mocap and fused), observations,
# commands, onboard state, mode changes, supervisor verdicts.
OFFBOARD_CHANNELS = {"/mocap", "/pose", "/observation", "/cmd", "/state", "/mode", "/supervisor"}


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, Path]:
    """One demo run on a 0.3 m straight CSV path with --log and --plot."""
    tmp = tmp_path_factory.mktemp("demo")
    csv = tmp / "short.csv"
    csv.write_text("x,y\n0,0\n0.3,0\n")
    log_dir, plot = tmp / "logs", tmp / "demo.png"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "salamander",
            "demo",
            "--path",
            str(csv),
            "--controller",
            "pi",
            "--json",
            "--log",
            str(log_dir),
            "--plot",
            str(plot),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), log_dir, plot


def test_the_demo_completes_and_prints_eval_metrics_with_onboard_counters(demo) -> None:
    out, _, _ = demo
    assert out["completed"] is True
    for key in (
        "rms_cross_track_m",
        "max_cross_track_m",
        "mean_cross_track_m",
        "duration_s",
        "path_length_m",
        "reason",
    ):
        assert key in out
    assert isinstance(out["rejections"], dict)
    assert isinstance(out["clamped"], int)
    assert set(out["cpu_share"]) == {"onboard", "offboard"}


def test_the_demo_draws_the_plot(demo) -> None:
    _, _, plot = demo
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_offboard_log_holds_every_message_kind_with_read_log(demo) -> None:
    _, log_dir, _ = demo
    (log,) = log_dir.glob("offboard-*.mcap")
    kinds = Counter(channel for channel, _, _ in read_log(log))
    assert set(kinds) >= OFFBOARD_CHANNELS, kinds


def test_the_offboard_log_opens_with_the_mcap_reader(demo) -> None:
    from mcap.reader import make_reader

    _, log_dir, _ = demo
    (log,) = log_dir.glob("offboard-*.mcap")
    with log.open("rb") as f:
        reader = make_reader(f)
        topics = {channel.topic for _, channel, _ in reader.iter_messages()}
        summary = reader.get_summary()
    assert topics >= OFFBOARD_CHANNELS
    assert summary is not None and summary.statistics.message_count > 0
    mode_changes = [
        json.loads(m.data)
        for _, ch, m in make_reader(log.open("rb")).iter_messages()
        if ch.topic == "/mode"
    ]
    assert {"mode", "reason"} <= set(mode_changes[0])


def test_the_onboard_log_of_the_demo_opens_too(demo) -> None:
    _, log_dir, _ = demo
    (log,) = log_dir.glob("onboard-*.mcap")
    kinds = {channel for channel, _, _ in read_log(log)}
    assert {"/mode", "/state"} <= kinds, kinds


EVAL = [sys.executable, "-m", "salamander", "eval"]
HIGH_LEVEL_KEYS = ("commands_walk", "commands_stop", "stops_by_cause", "fusion", "supervisor")


def test_eval_reports_the_high_level_figures_the_demo_reports(demo, tmp_path) -> None:
    out, _, _ = demo
    csv = tmp_path / "short.csv"
    csv.write_text("x,y\n0,0\n0.3,0\n")
    proc = subprocess.run(
        [*EVAL, "--path", str(csv), "--controller", "pi", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    ev = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in HIGH_LEVEL_KEYS:
        assert key in out and key in ev, key
    assert set(ev["fusion"]) == set(out["fusion"])
    assert set(ev["supervisor"]) == set(out["supervisor"])
    assert ev["supervisor"]["cause"] == out["supervisor"]["cause"] == "complete"
    assert ev["stops_by_cause"].get("complete") and out["stops_by_cause"].get("complete")
