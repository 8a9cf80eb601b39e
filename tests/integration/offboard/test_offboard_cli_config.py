"""`salamander offboard` and `salamander demo` refuse bad config and flags with exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from offboard.config import DEFAULT_CONFIG
from offboard.mocap.base import MocapConfig
from offboard.simulated_config import load_simulated_config
from salamander.cli import main
from typedconfig import ConfigError, read_yaml


def _config(tmp_path: Path, offboard: dict) -> Path:
    data = read_yaml(DEFAULT_CONFIG)
    data["offboard"] = offboard
    p = tmp_path / "planner.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_the_shipped_planner_file_loads_with_default_offboard_settings() -> None:
    cfg = load_simulated_config()
    assert cfg.offboard.mocap == MocapConfig("sim")
    assert cfg.offboard.supervisor.corridor_m == 0.5


def test_an_unknown_offboard_key_names_the_file_and_the_key(tmp_path: Path) -> None:
    p = _config(tmp_path, {"bogus": 1})
    with pytest.raises(ConfigError) as err:
        load_simulated_config(p)
    assert err.value.key == "offboard.bogus"
    assert str(p) in str(err.value)


def test_an_out_of_range_value_names_the_allowed_range(tmp_path: Path) -> None:
    p = _config(tmp_path, {"supervisor": {"mocap_timeout": 100.0}})
    with pytest.raises(
        ConfigError, match=r"offboard.supervisor.mocap_timeout.*allowed \[0.001, 10.0\]"
    ):
        load_simulated_config(p)


def test_a_wrong_type_in_the_sim_source_is_refused(tmp_path: Path) -> None:
    p = _config(tmp_path, {"mocap": {"source": "sim", "sim": {"body": 3}}})
    with pytest.raises(ConfigError, match=r"offboard\.mocap\.sim\.body"):
        load_simulated_config(p)


def test_the_corridor_is_set_once_in_the_supervisor_section(tmp_path: Path) -> None:
    p = _config(tmp_path, {"supervisor": {"corridor_m": 0.2}})
    assert load_simulated_config(p).offboard.supervisor.corridor_m == 0.2


def test_supervisor_causes_recover_automatically_unless_configured_arm(tmp_path: Path) -> None:
    assert load_simulated_config().offboard.recovery.pose == "auto"
    p = _config(tmp_path, {"recovery": {"pose": "arm"}})
    assert load_simulated_config(p).offboard.recovery.pose == "arm"


def test_an_unknown_recovery_choice_names_the_key_and_the_choices(tmp_path: Path) -> None:
    p = _config(tmp_path, {"recovery": {"heartbeat": "manual"}})
    with pytest.raises(ConfigError, match=r"offboard\.recovery\.heartbeat.*auto.*arm"):
        load_simulated_config(p)


@pytest.mark.parametrize("command", ["offboard", "demo"])
def test_a_missing_config_file_exits_2_naming_it(command: str, capsys) -> None:
    rc = main([command, "--path", "sine", "--controller", "pi", "--config", "/nonexistent.yaml"])
    assert rc == 2
    assert "/nonexistent.yaml" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["offboard", "demo"])
def test_an_unknown_controller_exits_2_listing_the_known_ones(command: str, capsys) -> None:
    rc = main([command, "--path", "sine", "--controller", "nope"])
    assert rc == 2
    assert "pure-pursuit" in capsys.readouterr().err


def test_an_unknown_path_exits_2(capsys) -> None:
    assert main(["offboard", "--path", "zigzag", "--controller", "pi"]) == 2
    assert "zigzag" in capsys.readouterr().err


def test_a_bad_endpoint_flag_exits_2(capsys) -> None:
    rc = main(["offboard", "--path", "sine", "--controller", "pi", "--zenoh-connect", "nonsense"])
    assert rc == 2
    assert "nonsense" in capsys.readouterr().err


def test_a_missing_calibration_file_exits_2_naming_it(capsys) -> None:
    rc = main(
        ["offboard", "--path", "sine", "--controller", "pi", "--calibration", "/nonexistent.yaml"]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "/nonexistent.yaml" in err and "calibration file not found" in err
