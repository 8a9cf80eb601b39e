"""Hosts need not share a wall clock: the heartbeat exchange estimates each peer's offset.

The offboard (or an operator tool) runs with its wall clock shifted (``host_env``; monotonic
clocks untouched, as on a host whose clock is simply set differently). The test reads the robot's
State and speaks the heartbeat exchange with ``doc_peer``, which packs and parses messages from
docs/protocol.md by itself.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from tests.hil import doc_peer
from tests.hil.rig import ROBOT_ID, Rig, host_env
from wire.protocol import EStopAction, Mode, heartbeat_key

pytestmark = pytest.mark.hil

PATH_TIMEOUT_S = 120.0


def _states_with_clock(rig: Rig, since: float) -> list[dict]:
    with rig.stream.lock:
        raw = [p for rx, p in rig.stream.raw_states if rx >= since]
    return [doc_peer.state_fields(doc_peer.parse(p).payload) for p in raw]


@pytest.mark.slow
@pytest.mark.parametrize("shift_s", [3.0, -3.0], ids=["ahead-3s", "behind-3s"])
def test_a_straight_path_completes_with_the_offboard_wall_clock_shifted(
    rig: Rig, shift_s: float
) -> None:
    rig.start_onboard()
    t0 = time.monotonic()
    offboard = rig.start_offboard(
        "straight", "pure-pursuit", rig.short_config, env=host_env(wall_shift_s=shift_s)
    )
    status = offboard.proc.wait(timeout=PATH_TIMEOUT_S)
    out = json.loads(offboard.stdout_text().splitlines()[-1])
    walked = [s for s in _states_with_clock(rig, t0) if s["mode"] == "WALK"]
    offsets = [c["offset_s"] for s in walked for c in s["clocks"].values()]

    assert status == 0, offboard.stderr_tail()
    assert out["completed"] is True
    assert walked, "the robot never walked"
    assert offsets and all(abs(o - shift_s) < 0.02 for o in offsets)
    assert abs(out["onboard_clock"]["offset_s"] + shift_s) < 0.02


def test_a_documented_peer_gets_its_clock_estimated_within_2_s_of_its_first_heartbeat(
    rig: Rig,
) -> None:
    rig.start_onboard()
    assert rig.link is not None
    peer = doc_peer.DocPeer(shift_s=3600.0)  # an hour ahead
    publish = rig.link.publisher(heartbeat_key(ROBOT_ID, "offboard"))
    heard: dict[str, tuple[int, int, int]] = {}
    lock = threading.Lock()

    def on_onboard_heartbeat(_key: str, payload: bytes) -> None:
        rx = peer.now_ns()
        msg = doc_peer.parse(payload)
        _role, _uptime, echoes = doc_peer.heartbeat_fields(msg.payload)
        with lock:
            heard["last"] = (msg.session, msg.stamp_ns, rx)
            for session, t1, t2 in echoes:
                if session == peer.session:
                    heard["exchange"] = (t1, t2, msg.stamp_ns, rx)  # type: ignore[assignment]

    rig.link.subscribe(heartbeat_key(ROBOT_ID, "onboard"), on_onboard_heartbeat)
    t_first = time.monotonic()
    estimate = None
    while time.monotonic() - t_first < 5.0 and estimate is None:
        with lock:
            echo = [heard["last"]] if "last" in heard else []
        publish(peer.heartbeat(doc_peer.ROLE_OPERATOR, time.monotonic() - t_first, echo))
        time.sleep(0.05)
        for rx, payload in list(rig.stream.raw_states):
            if rx < t_first:
                continue
            clocks = doc_peer.state_fields(doc_peer.parse(payload).payload)["clocks"]
            if peer.session in clocks:
                estimate = (rx - t_first, clocks[peer.session])
                break
    with lock:
        t1, t2, t3, t4 = heard["exchange"]  # type: ignore[misc]

    assert estimate is not None, "the onboard never reported an estimate of the peer's clock"
    after_s, clock = estimate
    assert after_s < 2.0
    assert abs(clock["offset_s"] - 3600.0) < 0.02
    assert clock["uncertainty_s"] <= clock["rtt_s"] / 2 + 1e-9
    # The same exchange seen from the peer's side (the NTP formula of docs/protocol.md).
    assert abs(((t2 - t1) + (t3 - t4)) / 2e9 + 3600.0) < 0.02


def _operator_tool(rig: Rig, shift_s: float, *argv: str) -> subprocess.CompletedProcess:
    """``salamander <argv>`` against the rig's onboard from a host whose wall clock is shifted."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "salamander",
            *argv,
            "--robot-id",
            ROBOT_ID,
            "--zenoh-connect",
            rig.endpoint,
            "--timeout",
            "10",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=host_env(wall_shift_s=shift_s),
    )


@pytest.mark.parametrize("shift_s", [-5.0, -0.15, 0.06, 5.0])
def test_estop_reset_and_arm_from_a_host_with_a_skewed_clock_are_accepted(
    rig: Rig, shift_s: float
) -> None:
    rig.start_onboard()
    since = time.monotonic()
    rig.send_estop(EStopAction.ESTOP)
    rig.wait_mode(Mode.ESTOP, since, timeout=5.0)
    t_reset = time.monotonic()
    reset = _operator_tool(rig, shift_s, "estop", "--reset")
    _, after = rig.wait_state(lambda s: s.mode is not Mode.ESTOP, t_reset, timeout=5.0)
    t_arm = time.monotonic()
    arm = _operator_tool(rig, shift_s, "arm")
    _, armed = rig.wait_state(lambda s: s.armed, t_arm, timeout=5.0)

    assert reset.returncode == 0, reset.stderr
    assert "reset confirmed" in reset.stdout
    offset = re.search(r"robot clock ([+-][0-9.]+) s", reset.stdout)
    assert offset is not None and abs(float(offset.group(1)) + shift_s) < 0.02
    assert after.mode is Mode.STAND and not after.armed
    assert arm.returncode == 0, arm.stderr
    assert "arm confirmed" in arm.stdout
    assert armed.mode is Mode.STAND


def test_a_step_of_the_offboard_clock_while_walking_is_a_reported_clock_jump(
    rig: Rig, tmp_path
) -> None:
    step_file = tmp_path / "step-now"
    rig.start_onboard()
    offboard = rig.start_offboard(
        "straight",
        "pure-pursuit",
        None,
        env=host_env(wall_shift_s=-3.0, step_s=1.0, step_file=step_file),
    )
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    time.sleep(0.5)
    t_step = time.monotonic()
    step_file.write_text("")

    def jumped(payload_state: dict) -> bool:
        return any(c["jumps"] >= 1 for c in payload_state["clocks"].values())

    deadline = time.monotonic() + 5.0
    reported = None
    while reported is None and time.monotonic() < deadline:
        for s in _states_with_clock(rig, t_step):
            if jumped(s):
                reported = s
                break
        time.sleep(0.05)
    time.sleep(1.0)  # the new clock holds: the estimate re-syncs to it
    (clock,) = _states_with_clock(rig, time.monotonic() - 0.2)[-1]["clocks"].values()
    offboard.signal(signal.SIGINT)
    offboard.proc.wait(timeout=10.0)

    assert reported is not None, "no State reported the clock jump"
    assert clock["jumps"] == 1
    assert abs(clock["offset_s"] - (-2.0)) < 0.02  # re-synced to the stepped clock, reported
    assert "jumped by" in offboard.stderr_tail(200)
