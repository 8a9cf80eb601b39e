"""Key expressions: one root per robot, validated names."""

from __future__ import annotations

import pytest

from wire.protocol import (
    cmd_key,
    estop_key,
    heartbeat_key,
    mocap_key,
    mocap_wildcard,
    robot_root,
    state_key,
)


def test_keys_live_under_the_robot_root() -> None:
    assert robot_root("sal-01") == "salamander/sal-01"
    assert cmd_key("sal-01") == "salamander/sal-01/cmd"
    assert state_key("sal-01") == "salamander/sal-01/state"
    assert heartbeat_key("sal-01", "onboard") == "salamander/sal-01/heartbeat/onboard"
    assert heartbeat_key("sal-01", "offboard") == "salamander/sal-01/heartbeat/offboard"
    assert estop_key("sal-01") == "salamander/sal-01/estop"
    assert mocap_key("sal-01", "trunk") == "salamander/sal-01/mocap/trunk"
    assert mocap_wildcard("sal-01") == "salamander/sal-01/mocap/*"


@pytest.mark.parametrize("bad", ["", "a/b", "*", "**", "robot 1", "r$1", "r?", "r#", "x" * 65, "é"])
def test_robot_ids_that_would_break_a_key_expression_are_refused(bad: str) -> None:
    with pytest.raises(ValueError, match=r"invalid robot id .*: use 1-64 characters"):
        cmd_key(bad)


def test_mocap_body_names_are_validated() -> None:
    with pytest.raises(ValueError, match="invalid mocap body name 'a/b'"):
        mocap_key("sal", "a/b")


def test_heartbeat_role_must_be_onboard_or_offboard() -> None:
    with pytest.raises(ValueError, match="use 'onboard' or 'offboard'"):
        heartbeat_key("sal", "planner")
