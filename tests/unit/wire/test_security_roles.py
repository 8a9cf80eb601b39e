"""Identity names, roles, endpoints and the ACL built from a roster (pure)."""

from __future__ import annotations

import pytest

from wire.security import (
    SecurityError,
    acl_config,
    common_name,
    is_loopback,
    is_operator,
    may_command,
    role_of,
    split_sender,
    tls_endpoints,
)


def test_a_name_starts_with_its_role() -> None:
    assert common_name("robot", "A") == "robot-A"
    assert common_name("planner", "A") == "planner-A"
    assert common_name("operator") == "operator"
    assert common_name("operator", "alice") == "operator-alice"
    assert common_name("operator", "operator-alice") == "operator-alice"


def test_robot_and_planner_names_need_a_robot_id() -> None:
    with pytest.raises(SecurityError, match="needs a robot id"):
        common_name("planner")


def test_an_unknown_role_is_refused_with_the_known_ones() -> None:
    with pytest.raises(SecurityError, match="robot, planner, operator, observer, router"):
        common_name("admin", "x")


def test_a_name_without_a_role_prefix_is_refused() -> None:
    with pytest.raises(SecurityError, match="does not name its role"):
        role_of("alice")
    with pytest.raises(SecurityError, match="does not name its role"):
        role_of("planner")


def test_only_the_robots_planner_and_operators_may_command_it() -> None:
    assert may_command("planner-A", "A")
    assert may_command("operator-alice", "A")
    assert not may_command("planner-B", "A")
    assert not may_command("observer", "A")
    assert not may_command("robot-A", "A")


def test_only_operators_may_reset_and_arm() -> None:
    assert is_operator("operator") and is_operator("operator-bob")
    assert not is_operator("planner-A") and not is_operator("observer")


def test_the_sender_is_the_last_chunk_of_a_secure_key() -> None:
    assert split_sender("salamander/A/cmd/planner-A") == ("salamander/A/cmd", "planner-A")


@pytest.mark.parametrize(
    ("endpoint", "loopback"),
    [
        ("tcp/127.0.0.1:7447", True),
        ("tls/localhost:7447", True),
        ("tcp/[::1]:7447", True),
        ("tcp/0.0.0.0:7447", False),
        ("tcp/192.168.1.20:7447", False),
        ("tcp/robot.lab:7447", False),
    ],
)
def test_loopback_endpoints(endpoint: str, loopback: bool) -> None:
    assert is_loopback(endpoint) is loopback


def test_a_secure_link_turns_tcp_into_tls_and_refuses_other_protocols() -> None:
    assert tls_endpoints(["tcp/127.0.0.1:1", "tls/127.0.0.1:2"], "listen") == [
        "tls/127.0.0.1:1",
        "tls/127.0.0.1:2",
    ]
    with pytest.raises(SecurityError, match=r"listen endpoint 'udp/127.0.0.1:1'.*tls/"):
        tls_endpoints(["udp/127.0.0.1:1"], "listen")


def _puts(acl: dict, name: str) -> list[str]:
    rules = {r["id"]: r for r in acl["rules"]}
    policy = next(p for p in acl["policies"] if p["subjects"] == [name])
    return [
        k
        for rid in policy["rules"]
        if rules[rid]["flows"] == ["ingress"] and rules[rid]["messages"] == ["put"]
        for k in rules[rid]["key_exprs"]
    ]


def test_the_acl_denies_by_default_and_names_subjects_by_certificate() -> None:
    acl = acl_config(["robot-A", "planner-A", "observer"])
    assert acl["default_permission"] == "deny"
    assert {s["id"]: s["cert_common_names"] for s in acl["subjects"]} == {
        "robot-A": ["robot-A"],
        "planner-A": ["planner-A"],
        "observer": ["observer"],
    }


def test_each_identity_may_put_only_under_its_own_name() -> None:
    acl = acl_config(["robot-A", "planner-A", "operator", "observer"])
    assert _puts(acl, "planner-A") == [
        "salamander/A/cmd/planner-A",
        "salamander/A/heartbeat/offboard/planner-A",
    ]
    assert _puts(acl, "robot-A") == [
        "salamander/A/state/robot-A",
        "salamander/A/heartbeat/onboard/robot-A",
        "salamander/A/mocap/*/robot-A",
    ]
    assert all(k.endswith("/operator") for k in _puts(acl, "operator"))
    assert _puts(acl, "observer") == []
