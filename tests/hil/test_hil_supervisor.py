"""The offboard supervisor in the live system: mocap dropout and corridor exit stop the robot.

The offboard listens to poses relayed by the test (``Relay``) so the test can withhold them (a
dropout longer than ``mocap_timeout``) or shift them sideways (the robot leaving the corridor).
The offboard keeps commanding STOP, so the onboard's SAFE_STOP reason is ``stop command``.
"""

from __future__ import annotations

import json
import time

import pytest

from tests.hil.rig import Rig
from wire.protocol import Mode

pytestmark = pytest.mark.hil

DROPOUT_S = 1.0  # well past mocap_timeout (0.1 s)


def _walking(rig: Rig) -> float:
    rig.relay()
    rig.start_offboard("straight", "pure-pursuit", rig.relay_config)
    rx, _ = rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    time.sleep(0.5)
    return rx


def test_a_mocap_dropout_stops_the_robot_and_walking_resumes_when_poses_return(rig: Rig) -> None:
    rig.start_onboard()
    _walking(rig)
    relay = rig.relay()
    t_drop = time.monotonic()
    relay.withhold = True
    rx_stop, stopped = rig.wait_mode(Mode.SAFE_STOP, t_drop, timeout=5.0)
    time.sleep(max(0.0, DROPOUT_S - (time.monotonic() - t_drop)))
    during = rig.stream.states_since(rx_stop)
    t_back = time.monotonic()
    relay.withhold = False
    rx_walk, _ = rig.wait_mode(Mode.WALK, t_back, timeout=5.0)

    assert stopped.mode_reason == "stop command: mocap stale"  # the offboard's STOP, with its cause
    assert all(s.mode == Mode.SAFE_STOP for _, s in during)
    assert rx_walk > t_back


def test_leaving_the_corridor_stops_the_robot_and_ends_the_run_not_completed(rig: Rig) -> None:
    rig.start_onboard()
    _walking(rig)
    offboard = rig._children[-1]
    t_drift = time.monotonic()
    rig.relay().drift(0.3)  # m/s sideways: below fusion's speed gate, out of 0.5 m in ~2 s
    _, stopped = rig.wait_mode(Mode.SAFE_STOP, t_drift, timeout=10.0)
    status = offboard.proc.wait(timeout=10.0)
    out = json.loads(offboard.stdout_text().splitlines()[-1])

    assert stopped.mode_reason == "stop command: corridor"
    assert status == 1
    assert out["completed"] is False
    assert "corridor" in out["reason"]
