"""Safety under hostile or unlucky inputs, against a real `salamander onboard` (MuJoCo, real time).

Every message the test sends is built by ``tests/hil/doc_peer.py`` from docs/protocol.md, on a
zenoh session with zenoh's default configuration:

- an e-stop stamped by a clock 5 s or 0.15 s behind, or 0.06 s or 5 s ahead, is applied;
- a RESET flood (~1 kHz) after an e-stop never makes the robot walk although the offboard keeps
  commanding; `salamander arm` then does;
- a 100 MB message on the command key is dropped by the transport: the robot keeps walking (the
  loop never stalls into the watchdog), it never reaches the protocol's size check, and the
  onboard's resident memory grows by less than 50 MB (the loop's worst period around it is a
  timing figure: ``benchmarks/bench_safety.py``, key ``safety.oversized``);
- a command with the planner's session id and sequence number 2^64-1 is refused (``seq_jump``)
  and the planner keeps commanding;
- a mocap dropout whose recovery is configured ``arm`` keeps the robot stopped after the poses
  return, until an operator arms.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from tests.cli import salamander
from tests.hil.doc_peer import (
    COMMAND,
    COMMAND_PAYLOAD,
    ESTOP_ARM,
    ESTOP_RESET,
    U64_MAX,
    DocSession,
    header_fields,
    message,
)
from tests.hil.rig import ROBOT_ID, Rig
from typedconfig import read_yaml
from wire.protocol import EStopAction, Mode

pytestmark = pytest.mark.hil

COMMAND_PERIOD_S = 0.05
FLOOD_S = 2.0
FLOOD_PERIOD_S = 0.001
BIG_BYTES = 100_000_000
RSS_GROWTH_MAX_KB = 50 * 1024


class Walker:
    """A planner stand-in: commands a straight walk from a DocSession at 20 Hz on its own thread."""

    def __init__(self, peer: DocSession) -> None:
        self.peer = peer
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="doc-walker", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(COMMAND_PERIOD_S):
            self.peer.command(0.04, 0.04)

    def stop(self) -> None:
        """Stop commanding."""
        self._stop.set()
        self._thread.join(timeout=5.0)


@pytest.fixture
def walking(rig: Rig) -> Iterator[DocSession]:
    """An onboard armed and walking under a DocSession's commands (the peer is yielded)."""
    rig.start_onboard()
    with DocSession(rig.endpoint, ROBOT_ID) as peer:
        t0 = time.monotonic()
        peer.estop(ESTOP_ARM)
        walker = Walker(peer)
        try:
            rig.wait_mode(Mode.WALK, t0, timeout=10.0)
            yield peer
        finally:
            walker.stop()


@pytest.mark.parametrize("skew_s", [-5.0, -0.15, 0.06, 5.0])
def test_an_estop_from_a_skewed_clock_is_applied(
    rig: Rig, walking: DocSession, skew_s: float
) -> None:
    with DocSession(rig.endpoint, ROBOT_ID, clock_skew_s=skew_s) as skewed:
        time.sleep(0.5)  # zenoh routes a new session's publications after a moment
        t = time.monotonic()
        skewed.estop()
        _, state = rig.wait_mode(Mode.ESTOP, t, timeout=5.0)
    assert state.mode_reason == "e-stop"
    assert "e-stop applied although it failed the" in rig.onboard.stderr_tail(200)  # type: ignore[union-attr]


SHIFT_CLOCK = """import time
_shift = float({shift!r})
_time, _time_ns = time.time, time.time_ns
time.time = lambda: _time() + _shift
time.time_ns = lambda: _time_ns() + round(_shift * 1e9)
"""


@pytest.mark.parametrize("skew_s", [-0.15, 0.06])
def test_salamander_estop_from_a_host_with_a_skewed_clock_is_confirmed(
    rig: Rig, walking: DocSession, tmp_path: Path, skew_s: float
) -> None:
    # Only that process's wall clock moves (a sitecustomize), monotonic time is left alone.
    (tmp_path / "sitecustomize.py").write_text(SHIFT_CLOCK.format(shift=skew_s))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    link = ["--zenoh-connect", rig.endpoint]
    out = salamander("estop", "--robot-id", ROBOT_ID, *link, timeout=30, env=env)
    assert out.returncode == 0, out.stderr
    assert "estop confirmed: mode ESTOP" in out.stdout


def test_a_reset_flood_after_an_estop_never_walks_and_arm_then_does(rig: Rig) -> None:
    rig.start_onboard()
    offboard = rig.start_offboard()
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    with (
        DocSession(rig.endpoint, ROBOT_ID) as operator,
        DocSession(rig.endpoint, ROBOT_ID) as flood,
    ):
        time.sleep(0.5)
        t_estop = time.monotonic()
        operator.estop()
        rig.wait_mode(Mode.ESTOP, t_estop, timeout=5.0)
        t_flood = time.monotonic()
        sent = 0
        while time.monotonic() - t_flood < FLOOD_S:
            flood.estop(ESTOP_RESET)
            sent += 1
            time.sleep(FLOOD_PERIOD_S)
        time.sleep(0.5)
        during = rig.stream.states_since(t_flood)
    t_arm = time.monotonic()
    link = ["--zenoh-connect", rig.endpoint]
    arm = salamander("arm", "--robot-id", ROBOT_ID, *link, timeout=30)
    rig.wait_mode(Mode.WALK, t_arm, timeout=10.0)

    assert sent >= 500
    assert offboard.proc.poll() is None  # the planner kept commanding throughout
    assert len(during) >= 50
    assert all(s.mode != Mode.WALK for _, s in during)
    assert during[-1][1].mode_reason.startswith("disarmed")
    assert "waiting for arm" in offboard.stderr_tail(200)
    assert arm.returncode == 0, arm.stderr


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError(f"no VmRSS in /proc/{pid}/status")


def test_a_100_mb_message_is_dropped_by_the_transport_and_costs_no_memory(
    rig: Rig, walking: DocSession
) -> None:
    pid = rig.onboard.pid  # type: ignore[union-attr]
    time.sleep(1.0)
    rss_before = _rss_kb(pid)
    t_put = time.monotonic()
    attacker = subprocess.run(
        [sys.executable, "-m", "tests.hil.doc_peer", rig.endpoint, ROBOT_ID, "cmd", str(BIG_BYTES)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    time.sleep(1.0)
    after = rig.stream.states_since(t_put)
    rss_after = _rss_kb(pid)

    assert attacker.returncode == 0, attacker.stderr
    assert after
    assert all(s.mode == Mode.WALK for _, s in after), {s.mode_reason for _, s in after}
    assert rss_after - rss_before < RSS_GROWTH_MAX_KB, (rss_before, rss_after)
    assert after[-1][1].rejections.get("too_large", 0) == 0  # never reached the protocol check


def test_a_seq_2_64_minus_1_packet_is_refused_and_does_not_lock_the_planner_out(
    rig: Rig,
) -> None:
    rig.start_onboard()
    # Scouting is off: the test sees the planner's commands only over a link of its own.
    rig.start_offboard("straight", "pure-pursuit", None, "--zenoh-connect", rig.test_endpoint)
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    planner: list[int] = []
    assert rig.link is not None
    rig.link.subscribe(
        f"salamander/{ROBOT_ID}/cmd",
        lambda _k, p: (
            planner.append(header_fields(p)[1]) if header_fields(p)[0] == COMMAND else None
        ),
    )
    deadline = time.monotonic() + 5.0
    while not planner and time.monotonic() < deadline:
        time.sleep(0.01)
    assert planner, "no planner command seen"
    session = planner[-1]
    with DocSession(rig.endpoint, ROBOT_ID) as attacker:
        time.sleep(0.5)
        t = time.monotonic()
        payload = COMMAND_PAYLOAD.pack(0.0, 0.0, 0.0, 0)
        attacker.put("cmd", message(COMMAND, payload, session, U64_MAX, time.time_ns()))
        _, refused = rig.wait_state(lambda s: s.rejections.get("seq_jump", 0) >= 1, t, 5.0)
    time.sleep(1.0)
    after = rig.stream.states_since(t)

    assert all(s.mode == Mode.WALK for _, s in after), {(s.mode, s.mode_reason) for _, s in after}
    assert all(s.last_cmd_seq is not None and s.last_cmd_seq < U64_MAX for _, s in after)
    assert after[-1][1].last_cmd_seq > refused.last_cmd_seq  # type: ignore[operator]


def test_a_mocap_dropout_configured_arm_holds_the_robot_until_an_operator_arms(
    rig: Rig, tmp_path: Path
) -> None:
    rig.start_onboard()
    rig.relay()
    data = read_yaml(rig.relay_config)
    data.setdefault("offboard", {})["recovery"] = {"pose": "arm"}
    config = tmp_path / "planner-pose-arm.yaml"
    config.write_text(yaml.safe_dump(data, sort_keys=False))
    offboard = rig.start_offboard(
        "straight", "pure-pursuit", config, "--zenoh-connect", rig.test_endpoint
    )
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    relay = rig.relay()
    t_drop = time.monotonic()
    relay.withhold = True
    rig.wait_mode(Mode.SAFE_STOP, t_drop, timeout=5.0)
    time.sleep(0.5)
    t_back = time.monotonic()
    relay.withhold = False
    time.sleep(1.0)
    after_return = rig.stream.states_since(t_back)
    t_arm = time.monotonic()
    rig.send_estop(EStopAction.ARM)
    rig.wait_mode(Mode.WALK, t_arm, timeout=5.0)

    assert len(after_return) >= 10
    assert all(s.mode == Mode.SAFE_STOP for _, s in after_return)
    assert "waiting for arm (stopped for pose)" in offboard.stderr_tail(200)
