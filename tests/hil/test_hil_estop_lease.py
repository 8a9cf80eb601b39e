"""E-stop latch, arming and the command lease with real processes.

An e-stop holds the robot although the offboard keeps commanding, until a reset; the reset leaves
it standing disarmed until an arm; a second offboard is refused (reason ``lease``) while the first
is live, and takes over (WALK) once the first is gone and its lease has expired.
"""

from __future__ import annotations

import signal
import time

import pytest

from tests.hil.rig import LEASE_S, Rig, kill_group
from wire.protocol import EStopAction, Mode

pytestmark = pytest.mark.hil

HOLD_S = 1.0


def test_an_estop_latches_until_reset_and_arm_while_the_offboard_keeps_commanding(
    rig: Rig,
) -> None:
    rig.start_onboard()
    offboard = rig.start_offboard()
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    t_estop = time.monotonic()
    rig.send_estop(EStopAction.ESTOP)
    rx_estop, _ = rig.wait_mode(Mode.ESTOP, t_estop, timeout=5.0)
    time.sleep(HOLD_S)
    held = rig.stream.states_since(rx_estop)
    t_reset = time.monotonic()
    rig.send_estop(EStopAction.RESET)
    rx_stand, _ = rig.wait_mode(Mode.STAND, t_reset, timeout=5.0)
    time.sleep(HOLD_S)
    disarmed = rig.stream.states_since(rx_stand)
    t_arm = time.monotonic()
    rig.send_estop(EStopAction.ARM)
    rig.wait_mode(Mode.WALK, t_arm, timeout=5.0)

    assert offboard.proc.poll() is None  # it was commanding all along
    assert len(held) >= 10
    assert all(s.mode == Mode.ESTOP for _, s in held)
    assert len(disarmed) >= 10
    assert all(s.mode == Mode.STAND and s.mode_reason.startswith("disarmed") for _, s in disarmed)


def test_a_second_offboard_is_refused_while_the_first_is_live_and_takes_over_after(
    rig: Rig,
) -> None:
    rig.start_onboard()
    first = rig.start_offboard()
    rig.wait_mode(Mode.WALK, time.monotonic(), timeout=30.0)
    base = rig.stream.last_state()
    lease0 = base.rejections.get("lease", 0) if base is not None else 0
    second = rig.start_offboard()
    t1 = time.monotonic()
    _, refused = rig.wait_state(lambda s: s.rejections.get("lease", 0) >= lease0 + 20, t1, 30.0)
    after_start = rig.stream.states_since(t1)
    t_kill = kill_group(first, signal.SIGKILL)
    rx_stop, _ = rig.wait_mode(Mode.SAFE_STOP, t_kill, timeout=5.0)
    rx_walk, _ = rig.wait_mode(Mode.WALK, rx_stop, timeout=10.0)

    assert all(s.mode == Mode.WALK for rx, s in after_start if rx < t_kill)
    assert refused.mode == Mode.WALK  # the first offboard kept the robot walking
    assert second.proc.poll() is None
    assert rx_walk - t_kill >= LEASE_S * 0.5  # not before the old lease ran out
