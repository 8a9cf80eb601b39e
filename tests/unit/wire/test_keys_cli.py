"""`salamander keys` and the --secure / --identity flags: errors name the fix (exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from salamander.cli import main


def test_keys_init_refuses_an_existing_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main(["keys", "init", str(tmp_path / "k"), "--robot-id", "A"]) == 0
    assert main(["keys", "init", str(tmp_path / "k"), "--robot-id", "A"]) == 2
    assert "--force" in capsys.readouterr().err


def test_keys_add_prefixes_the_role(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["keys", "init", str(tmp_path / "k"), "--robot-id", "A"]) == 0
    assert main(["keys", "add", "alice", "--role", "operator", "--dir", str(tmp_path / "k")]) == 0
    assert (tmp_path / "k" / "operator-alice.key").is_file()


def test_an_identity_without_a_keys_directory_is_refused(capsys: pytest.CaptureFixture) -> None:
    assert main(["monitor", "--identity", "observer", "--count", "1"]) == 2
    assert "add --secure DIR" in capsys.readouterr().err


def test_an_identity_that_is_not_in_the_directory_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main(["keys", "init", str(tmp_path / "k"), "--robot-id", "A"]) == 0
    code = main(["estop", "--secure", str(tmp_path / "k"), "--identity", "operator-zoe"])
    assert code == 2
    assert "salamander keys add" in capsys.readouterr().err


def test_a_directory_without_a_ca_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["estop", "--secure", str(tmp_path)]) == 2
    assert "salamander keys init" in capsys.readouterr().err


def test_a_planner_identity_may_not_arm_at_start(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main(["keys", "init", str(tmp_path / "k"), "--robot-id", "A"]) == 0
    argv = ["offboard", "--path", "straight", "--controller", "pi", "--robot-id", "A"]
    assert main([*argv, "--secure", str(tmp_path / "k"), "--arm"]) == 2
    assert "salamander arm --secure DIR" in capsys.readouterr().err


def test_the_router_refuses_a_plaintext_endpoint_off_loopback(
    capsys: pytest.CaptureFixture,
) -> None:
    assert main(["router", "--listen", "tcp/0.0.0.0:7447", "--seconds", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "--secure DIR" in err and "--insecure" in err
