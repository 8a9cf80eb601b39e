"""`wire.keystore`: the CA and identity files (real keys made with cryptography)."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from wire.keystore import add_identity, init_keys
from wire.security import SecurityError, roster


def test_init_makes_a_ca_and_every_role_of_each_robot(tmp_path: Path) -> None:
    names = init_keys(tmp_path / "k", ["A", "B"])
    assert names == [
        "robot-A",
        "planner-A",
        "robot-B",
        "planner-B",
        "operator",
        "observer",
        "router",
    ]
    assert roster(tmp_path / "k") == sorted(names)


def test_private_keys_are_readable_by_their_owner_only(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["A"])
    for key in (tmp_path / "k").glob("*.key"):
        assert stat.S_IMODE(key.stat().st_mode) == 0o600, key


def test_the_certificate_names_the_identity_and_the_hosts(tmp_path: Path) -> None:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    init_keys(tmp_path / "k", ["A"], hosts=("192.168.1.20", "robot-a.lab"))
    cert = x509.load_pem_x509_certificate((tmp_path / "k" / "robot-A.crt").read_bytes())
    assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == "robot-A"
    sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "robot-a.lab" in sans.get_values_for_type(x509.DNSName)
    assert {str(ip) for ip in sans.get_values_for_type(x509.IPAddress)} == {
        "127.0.0.1",
        "192.168.1.20",
    }


def test_an_existing_directory_is_never_overwritten_without_force(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["A"])
    before = (tmp_path / "k" / "ca.crt").read_bytes()
    with pytest.raises(SecurityError, match="--force"):
        init_keys(tmp_path / "k", ["B"])
    assert (tmp_path / "k" / "ca.crt").read_bytes() == before


def test_force_replaces_every_key_and_drops_the_old_identities(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["A"])
    init_keys(tmp_path / "k", ["B"], force=True)
    assert "robot-A" not in roster(tmp_path / "k")


def test_add_needs_the_ca(tmp_path: Path) -> None:
    with pytest.raises(SecurityError, match="salamander keys init"):
        add_identity(tmp_path, "operator-alice")
