"""Telemetry never stops control: a full disk or a file-size limit turns recording off, reported
in State, while the robot finishes its path; a log cut off by a kill still reads."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.cli import salamander
from tests.hil import doc_peer
from tests.hil.rig import Rig, host_env, kill_group
from wire.protocol import Mode

pytestmark = pytest.mark.hil

PATH_TIMEOUT_S = 120.0
FSIZE_LIMIT = 400 * 1024


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 128 KiB tmpfs: writing past it fails with ENOSPC, as on a full disk."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(mnt)], check=False)
    if r.returncode != 0:
        pytest.skip("mounting a tmpfs needs root (CAP_SYS_ADMIN)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _states(rig: Rig, since: float) -> list[tuple[float, dict]]:
    with rig.stream.lock:
        raw = [(rx, p) for rx, p in rig.stream.raw_states if rx >= since]
    return [(rx, doc_peer.state_fields(doc_peer.parse(p).payload)) for rx, p in raw]


def _walk_the_short_path(rig: Rig) -> tuple[int, dict]:
    offboard = rig.start_offboard("straight", "pure-pursuit", rig.short_config)
    status = offboard.proc.wait(timeout=PATH_TIMEOUT_S)
    return status, json.loads(offboard.stdout_text().splitlines()[-1])


def _stop(rig: Rig) -> int:
    assert rig.onboard is not None
    kill_group(rig.onboard, signal.SIGINT)
    return rig.onboard.proc.wait(timeout=20.0)


@pytest.mark.slow
@pytest.mark.parametrize("limit", ["disk-full", "file-size-limit"])
def test_a_log_write_error_turns_logging_off_and_the_robot_finishes_its_path(
    rig: Rig, tmp_path: Path, limit: str, request: pytest.FixtureRequest
) -> None:
    if limit == "disk-full":
        log_dir, env, code = request.getfixturevalue("small_disk"), None, "ENOSPC"
    else:
        log_dir, env, code = tmp_path / "logs", host_env(fsize_bytes=FSIZE_LIMIT), "EFBIG"
    t0 = time.monotonic()
    rig.start_onboard("--log", str(log_dir), env=env)
    status, out = _walk_the_short_path(rig)
    states = _states(rig, t0)
    failed = [(rx, s) for rx, s in states if s["log_state"] == "FAILED"]
    onboard_status = _stop(rig)

    assert status == 0 and out["completed"] is True
    assert failed, "no State reported the logging fault"
    _, first = failed[0]
    assert first["log_faults"] == 1
    assert any(code in f and "recording is off" in f for f in first["faults"])
    assert first["mode"] != "FAULT"
    after = [s for rx, s in states if rx >= failed[0][0]]
    assert all(s["log_state"] == "FAILED" for s in after)
    assert any(s["mode"] == "WALK" for s in after), "the fault came after the walk"
    assert onboard_status == 0
    assert code in rig.onboard.stderr_tail(200)  # type: ignore[union-attr]


def test_a_log_cut_off_by_a_kill_reads_with_log_info(rig: Rig, tmp_path: Path) -> None:
    log_dir = tmp_path / "logs"
    rig.start_onboard("--log", str(log_dir))
    rig.start_offboard("straight", "pure-pursuit", rig.short_config)
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    time.sleep(1.0)
    assert rig.onboard is not None
    kill_group(rig.onboard, signal.SIGKILL)
    rig.onboard.proc.wait(timeout=10.0)
    rig.onboard = None  # it is meant to be dead
    (log,) = log_dir.glob("onboard-*.mcap")
    r = salamander("log", "info", "--json", str(log), timeout=60, env=host_env())
    info = json.loads(r.stdout)

    assert r.returncode == 0, r.stderr
    assert info["complete"] is False
    assert info["channels"]["/state"] > 0 and info["channels"]["/cmd"] > 0
    assert info["span_s"] > 1.0
