"""The onboard config file: shipped defaults load; every bad value names file, key and range."""

from __future__ import annotations

from pathlib import Path

import pytest

from onboard.config import DEFAULT_CONFIG, OnboardConfig, load_onboard_config
from typedconfig import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "onboard.yaml"
    p.write_text(text)
    return p


def error_of(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_onboard_config(path)
    return str(info.value)


def test_shipped_file_holds_the_defaults() -> None:
    assert load_onboard_config() == OnboardConfig()
    assert load_onboard_config(DEFAULT_CONFIG).link.listen == ["tcp/127.0.0.1:7447"]


def test_partial_sections_keep_the_other_defaults(tmp_path) -> None:
    cfg = load_onboard_config(write(tmp_path, "link: {mode: peer}\nloop: {rate_hz: 100}\n"))
    assert cfg.link.listen == ["tcp/127.0.0.1:7447"]
    assert cfg.loop.rate_hz == 100.0 and cfg.loop.state_rate_hz == 50.0


def test_unknown_key_names_file_key_and_allowed_keys(tmp_path) -> None:
    p = write(tmp_path, "loop:\n  rate: 100\n")
    msg = error_of(p)
    assert str(p) in msg and "loop.rate" in msg and "unknown key" in msg and "rate_hz" in msg


def test_wrong_type_names_file_and_key(tmp_path) -> None:
    p = write(tmp_path, "loop:\n  rate_hz: fast\n")
    msg = error_of(p)
    assert str(p) in msg and "loop.rate_hz" in msg and "must be a number" in msg


def test_out_of_range_value_names_the_allowed_range(tmp_path) -> None:
    p = write(tmp_path, "modes:\n  cmd_timeout: 9\n")
    msg = error_of(p)
    assert str(p) in msg and "modes.cmd_timeout" in msg and "[0.01, 5.0]" in msg


def test_missing_file_is_named(tmp_path) -> None:
    p = tmp_path / "nope.yaml"
    msg = error_of(p)
    assert str(p) in msg and "file not found" in msg


def test_state_rate_above_loop_rate_is_refused(tmp_path) -> None:
    msg = error_of(write(tmp_path, "loop: {rate_hz: 100, state_rate_hz: 200}\n"))
    assert "loop.state_rate_hz" in msg and "rate_hz" in msg


def test_unknown_driver_argument_names_the_allowed_ones(tmp_path) -> None:
    msg = error_of(write(tmp_path, "driver: {name: mujoco, kwargs: {latncy: 0.01}}\n"))
    assert "driver.kwargs.latncy" in msg and "latency" in msg


def test_unknown_driver_name_lists_the_choices(tmp_path) -> None:
    msg = error_of(write(tmp_path, "driver: {name: ethercat}\n"))
    assert "driver.name" in msg and "mujoco, can, dynamixel" in msg


def test_invalid_robot_id_is_refused(tmp_path) -> None:
    msg = error_of(write(tmp_path, "robot_id: 'a/b'\n"))
    assert "robot_id" in msg and "A-Z" in msg
