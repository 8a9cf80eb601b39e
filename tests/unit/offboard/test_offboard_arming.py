"""The planner's arm gate: when it holds STOP waiting for an operator's arm."""

from __future__ import annotations

import pytest

from offboard.arming import ArmGate, StopRecovery
from typedconfig import ConfigError, load_section


def test_the_planner_waits_while_the_onboard_is_disarmed() -> None:
    assert ArmGate().hold(onboard_disarmed=True) == "waiting for arm"


def test_the_planner_may_walk_once_the_onboard_is_armed() -> None:
    assert ArmGate().hold(onboard_disarmed=False) is None


def test_an_auto_cause_does_not_make_the_planner_wait() -> None:
    gate = ArmGate()
    gate.note_stop("pose")
    assert gate.hold(onboard_disarmed=False) is None


def test_an_arm_cause_holds_until_an_operator_arms_even_with_the_onboard_armed() -> None:
    gate = ArmGate(StopRecovery(pose="arm"))
    gate.note_stop("pose")
    assert gate.hold(onboard_disarmed=False) == "waiting for arm (stopped for pose)"
    gate.armed_by_operator()
    assert gate.hold(onboard_disarmed=False) is None


def test_causes_without_a_recovery_setting_recover_automatically() -> None:
    assert StopRecovery().for_cause("complete") == "auto"


def test_recovery_config_refuses_an_unknown_choice_naming_key_and_choices() -> None:
    with pytest.raises(ConfigError, match=r"offboard\.recovery\.heartbeat.*auto.*arm"):
        load_section({"heartbeat": "later"}, StopRecovery, "planner.yaml", "offboard.recovery")
