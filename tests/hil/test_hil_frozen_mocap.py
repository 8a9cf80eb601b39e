"""Frozen mocap stops the robot: the pose repeats with fresh stamps while the robot walks.

The offboard listens to a relay (``doc_peer.FreezingRelay``, packing MocapPose from
docs/protocol.md) that forwards the simulated trunk pose and, on ``freeze()``, repeats the last
pose with fresh capture and send stamps. The supervisor's frozen rule (under 5 mm in 1.0 s while
walking) stops the robot with STOP commands and ends the run.
"""

from __future__ import annotations

import json
import time

import pytest

from tests.hil import doc_peer
from tests.hil.rig import ROBOT_ID, Rig
from wire.protocol import Mode, mocap_key

pytestmark = pytest.mark.hil

FROZEN_STOP_WITHIN_S = 1.5


def test_a_frozen_mocap_stream_ends_in_safe_stop_mocap_frozen_within_1_5_s(rig: Rig) -> None:
    rig.start_onboard()
    assert rig.link is not None
    relay = doc_peer.FreezingRelay(
        doc_peer.DocPeer(), rig.link.publisher(mocap_key(ROBOT_ID, "relay"))
    )
    rig.link.subscribe(mocap_key(ROBOT_ID, "trunk"), relay.on_pose)
    offboard = rig.start_offboard("straight", "pure-pursuit", rig.relay_config)
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    time.sleep(2.0)  # well into the walk
    t_freeze = relay.freeze()
    rx_stop, stopped = rig.wait_mode(Mode.SAFE_STOP, t_freeze, timeout=5.0)
    status = offboard.proc.wait(timeout=10.0)
    out = json.loads(offboard.stdout_text().splitlines()[-1])

    print(f"frozen mocap: freeze -> SAFE_STOP state {rx_stop - t_freeze:.3f} s")
    assert rx_stop - t_freeze < FROZEN_STOP_WITHIN_S
    # The offboard's STOP (not the watchdog), and the robot's own State names the cause.
    assert stopped.mode_reason == "stop command: mocap frozen"
    assert out["reason"].startswith("mocap frozen")
    assert out["stops_by_cause"].get("frozen", 0) > 0
    assert status == 1 and out["completed"] is False
