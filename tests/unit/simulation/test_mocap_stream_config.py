"""The ``sim_mocap`` section of an onboard config file belongs to the simulated mocap stream."""

from __future__ import annotations

from pathlib import Path

import pytest

from onboard.config import OnboardConfig, load_onboard_config
from salamander.common import load_onboard_file
from simulation.mocap_stream import MocapStreamConfig, load_stream_config
from typedconfig import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "onboard.yaml"
    p.write_text(text)
    return p


def test_an_absent_section_gives_the_documented_defaults() -> None:
    cfg = load_stream_config({}, "x.yaml")
    assert cfg == MocapStreamConfig()
    assert (cfg.enabled, cfg.body, cfg.rate_hz, cfg.seed) == (True, "trunk", 100.0, 0)


def test_the_onboard_file_gives_each_component_its_part(tmp_path: Path) -> None:
    p = write(tmp_path, "loop: {rate_hz: 100}\nsim_mocap: {rate_hz: 50, world_y_m: 1.5}\n")
    both = load_onboard_file(p)
    assert both.onboard.loop.rate_hz == 100.0
    assert both.sim_mocap.rate_hz == 50.0 and both.sim_mocap.world_y_m == 1.5


def test_an_unknown_stream_key_names_file_section_and_allowed_keys(tmp_path: Path) -> None:
    p = write(tmp_path, "sim_mocap: {rate: 50}\n")
    with pytest.raises(ConfigError) as info:
        load_onboard_file(p)
    msg = str(info.value)
    assert str(p) in msg and "sim_mocap.rate" in msg and "rate_hz" in msg


def test_an_out_of_range_stream_value_names_the_range(tmp_path: Path) -> None:
    p = write(tmp_path, "sim_mocap: {dropout_prob: 2}\n")
    with pytest.raises(ConfigError, match=r"sim_mocap\.dropout_prob.*\[0\.0, 1\.0\]"):
        load_onboard_file(p)


def test_a_body_name_that_cannot_be_a_key_is_refused(tmp_path: Path) -> None:
    p = write(tmp_path, "sim_mocap: {body: 'a/b'}\n")
    with pytest.raises(ConfigError, match=r"sim_mocap\.body"):
        load_onboard_file(p)


def test_the_robot_service_config_has_no_simulation_section(tmp_path: Path) -> None:
    assert "sim_mocap" not in {f for f in OnboardConfig.__dataclass_fields__}
    p = write(tmp_path, "sim_mocap: {rate_hz: 50}\n")
    with pytest.raises(ConfigError, match=r"sim_mocap.*unknown key"):
        load_onboard_config(p)
    assert load_onboard_config(p, attached=("sim_mocap",)) == OnboardConfig()
