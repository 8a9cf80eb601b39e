"""The supervisor's onboard rules: ESTOP and FAULT hold STOP, a disarmed robot waits for an arm."""

from __future__ import annotations

import pytest

from offboard.arming import StopRecovery
from offboard.supervisor import BLOCKING_MODES, Supervisor
from wire.protocol import Mode

GOOD = {"pose_age_s": 0.01, "heartbeat_age_s": 0.05, "cross_track_m": 0.1, "path_completed": False}


def check(s: Supervisor, t: float = 0.0, **changes: object):
    return s.check(t, **{**GOOD, **changes})  # type: ignore[arg-type]


@pytest.mark.parametrize("mode", [Mode.ESTOP, Mode.FAULT])
def test_an_onboard_in_estop_or_fault_holds_stop_without_a_latch(mode: Mode) -> None:
    v = check(Supervisor(), onboard_mode=mode)
    assert (v.ok, v.cause, v.latched) == (False, "onboard", False)
    assert v.reason == f"onboard in {mode.name}"


def test_only_estop_and_fault_block() -> None:
    assert set(BLOCKING_MODES) == {Mode.ESTOP, Mode.FAULT}


@pytest.mark.parametrize("mode", [None, Mode.STAND, Mode.WALK, Mode.SAFE_STOP])
def test_other_onboard_modes_and_no_state_yet_let_the_robot_walk(mode: Mode | None) -> None:
    assert check(Supervisor(), onboard_mode=mode).ok


def test_walking_resumes_once_the_onboard_leaves_estop() -> None:
    s = Supervisor()
    assert not check(s, onboard_mode=Mode.ESTOP).ok
    v = check(s, 0.1, onboard_mode=Mode.STAND)
    assert v.ok and v.changed


def test_the_planners_own_stop_causes_come_before_the_onboard_mode() -> None:
    v = check(Supervisor(), pose_age_s=0.5, onboard_mode=Mode.ESTOP)
    assert v.cause == "pose"


def test_a_new_onboard_mode_is_a_change_though_the_cause_stays() -> None:
    s = Supervisor()
    assert check(s, onboard_mode=Mode.ESTOP).changed
    assert not check(s, 0.1, onboard_mode=Mode.ESTOP).changed
    v = check(s, 0.2, onboard_mode=Mode.FAULT)
    assert v.cause == "onboard" and v.changed


def test_a_disarmed_onboard_makes_the_planner_wait_for_an_arm() -> None:
    s = Supervisor()
    v = check(s, onboard_mode=Mode.STAND, onboard_armed=False)
    assert (v.ok, v.cause) == (False, "arm")
    assert v.reason.startswith("waiting for arm")
    assert check(s, 0.1, onboard_mode=Mode.STAND, onboard_armed=True).ok


def test_a_stop_with_arm_recovery_waits_for_an_operator_arm_request() -> None:
    s = Supervisor(recovery=StopRecovery(pose="arm"))
    assert check(s, pose_age_s=0.5).cause == "pose"
    v = check(s, 0.1)  # fresh poses again, but the cause asks for an operator
    assert (v.ok, v.cause) == (False, "arm")
    assert "stopped for pose" in v.reason
    assert check(s, 0.2, arm_requests=0).cause == "arm"
    assert check(s, 0.3, arm_requests=1).ok


def test_an_arm_request_seen_before_the_stop_does_not_clear_it() -> None:
    s = Supervisor(recovery=StopRecovery(pose="arm"))
    assert check(s, arm_requests=3).ok
    check(s, 0.1, pose_age_s=0.5, arm_requests=3)
    assert check(s, 0.2, arm_requests=3).cause == "arm"
    assert check(s, 0.3, arm_requests=4).ok
