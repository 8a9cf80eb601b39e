"""`salamander demo` on a terminal: where to reach the robot, live progress, a table with units;
and `salamander monitor` with no link flags reads the running demo's states."""

from __future__ import annotations

import json
import os
import pty
import re
import select
import socket
import subprocess
import sys
import time

import pytest

pytestmark = [pytest.mark.hil, pytest.mark.slow]

ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Terminal:
    """A child process whose stdin, stdout and stderr are one pseudo-terminal."""

    def __init__(self, argv: list[str], env: dict[str, str]) -> None:
        self.master, slave = pty.openpty()
        self.proc = subprocess.Popen(
            argv, stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True
        )
        os.close(slave)
        self.text = ""

    def read_until(self, pattern: str, timeout: float) -> re.Match[str] | None:
        deadline = time.monotonic() + timeout
        while True:
            found = re.search(pattern, self.text)
            if found or time.monotonic() > deadline:
                return found
            ready, _, _ = select.select([self.master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:  # the child closed the terminal
                    chunk = b""
                if not chunk and self.proc.poll() is not None:
                    return re.search(pattern, self.text)
                self.text += chunk.decode(errors="replace")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(30)
        os.close(self.master)


@pytest.fixture(scope="module")
def session() -> dict:
    """One demo on the straight path under a pseudo-terminal, with a monitor run beside it."""
    env = dict(os.environ)
    # The documented default (tcp/127.0.0.1:7447) may be busy on a shared machine: the same
    # variable points the demo and the monitor at one free endpoint, with no link flags.
    env["SALAMANDER_ENDPOINT"] = _free_endpoint()
    env["PYTHONUNBUFFERED"] = "1"
    term = Terminal([sys.executable, "-m", "salamander", "demo", "--path", "straight"], env)
    out: dict = {"endpoint": env["SALAMANDER_ENDPOINT"]}
    try:
        # The documented promise: the line comes within 10 s of the start.
        out["watch"] = term.read_until(r"watch: salamander monitor[^\r\n]*", 10.0)
        term.read_until(r"mode WALK", 60.0)
        mon = subprocess.run(
            [sys.executable, "-m", "salamander", "monitor", "--count", "5", "--json"],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
            check=False,
        )
        out["monitor"] = mon
        term.read_until(r"wall time[^\r\n]*\r?\n", 300.0)
        term.proc.wait(60)
        out["status"] = term.proc.returncode
        out["text"] = term.text
    finally:
        term.close()
    return out


def test_the_endpoint_line_comes_within_ten_seconds_and_needs_no_flags(session) -> None:
    assert session["watch"] is not None, session.get("text", "")[-2000:]
    assert session["watch"].group(0).strip() == "watch: salamander monitor"
    assert f"listening on {session['endpoint']}" in session["text"]
    assert "stop:  salamander estop" in session["text"]
    assert "drive: salamander teleop" in session["text"]


def test_a_progress_line_is_redrawn_in_place_on_a_terminal(session) -> None:
    redraws = re.findall(r"\r\x1b\[2K(\[[#.]+\][^\r\n]*)", session["text"])
    assert len(redraws) >= 5
    last = ANSI.sub("", redraws[-1])
    assert re.search(r"\d+%\s+\d+:\d\d\s+cross-track -?\d+\.\d cm \(RMS \d+\.\d cm\)", last)
    assert "mode " in last


def test_the_run_ends_with_a_table_in_cm_s_and_m_per_s(session) -> None:
    text = session["text"]
    assert session["status"] == 0, text[-2000:]
    assert re.search(r"cross-track RMS\s+\d+\.\d cm", text)
    assert re.search(r"duration\s+\d+\.\d s", text)
    assert re.search(r"mean speed\s+\d\.\d{3} m/s", text)
    assert "{" not in text.split("demo: straight")[-1]  # no dict reprs


def test_monitor_with_no_link_flags_reads_the_demos_states(session) -> None:
    mon = session["monitor"]
    assert mon.returncode == 0, mon.stderr[-2000:]
    states = [json.loads(line) for line in mon.stdout.splitlines() if line.startswith("{")]
    assert len(states) == 5
    assert all(s["driver"] == "mujoco" for s in states)
    assert {s["mode"] for s in states} <= {"STAND", "WALK", "SAFE_STOP"}
