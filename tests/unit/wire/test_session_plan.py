"""What a LinkConfig resolves to: scouting off always; TLS, the ACL and tls/ endpoints when secure."""

from __future__ import annotations

from pathlib import Path

import pytest

from wire.keystore import init_keys
from wire.link import LinkConfig, session_plan
from wire.security import SecurityConfig, SecurityError


def test_every_session_turns_gossip_and_multicast_scouting_off() -> None:
    plan = session_plan(LinkConfig(connect=["tcp/127.0.0.1:7447"]))
    assert plan.entries["scouting/gossip/enabled"] is False
    assert plan.entries["scouting/multicast/enabled"] is False
    assert plan.identity is None


def test_a_secure_session_uses_mutual_tls_the_acl_and_tls_endpoints(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["A"])
    cfg = LinkConfig(
        listen=["tcp/127.0.0.1:7447"], security=SecurityConfig(dir=str(tmp_path / "k"))
    )
    plan = session_plan(cfg, "robot-A")
    assert plan.identity == "robot-A"
    assert plan.listen == ["tls/127.0.0.1:7447"]
    assert plan.entries["transport/link/tls/enable_mtls"] is True
    assert plan.entries["transport/link/tls/connect_certificate"].endswith("robot-A.crt")
    assert plan.entries["access_control"]["default_permission"] == "deny"
    assert plan.entries["scouting/gossip/enabled"] is False


def test_the_configured_identity_overrides_the_role_default(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["A"])
    sec = SecurityConfig(dir=str(tmp_path / "k"), identity="observer")
    assert session_plan(LinkConfig(security=sec), "operator").identity == "observer"


def test_a_secure_session_without_an_identity_says_how_to_give_one(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["A"])
    with pytest.raises(SecurityError, match="--identity NAME"):
        session_plan(LinkConfig(security=SecurityConfig(dir=str(tmp_path / "k"))))


def test_the_onboard_config_file_can_say_link_security(tmp_path: Path) -> None:
    from onboard.config import load_onboard_config

    f = tmp_path / "onboard.yaml"
    f.write_text("link:\n  security:\n    dir: /etc/salamander/keys\n    identity: robot-A\n")
    sec = load_onboard_config(f).link.security
    assert (sec.dir, sec.identity, sec.insecure) == ("/etc/salamander/keys", "robot-A", False)


def test_an_unknown_link_security_key_is_an_error_naming_it(tmp_path: Path) -> None:
    from onboard.config import load_onboard_config
    from typedconfig import ConfigError

    f = tmp_path / "onboard.yaml"
    f.write_text("link:\n  security:\n    keys: /etc/salamander/keys\n")
    with pytest.raises(ConfigError, match=r"link\.security\.keys"):
        load_onboard_config(f)
