"""High-level config sections load through typedconfig: ranges and unknown keys are errors."""

import pytest

from offboard.highlevel_config import HighLevelConfig, ObservationConfig, WindowConfig
from typedconfig import ConfigError, load_section


def test_defaults_load_from_an_empty_section():
    cfg = load_section({}, HighLevelConfig, "robot.yaml", "highlevel")
    assert cfg.window.n == 5
    assert cfg.path.spacing == 0.1


def test_nested_sections_load_and_validate():
    data = {
        "window": {"n": 8},
        "observation": {"integral": True},
        "reward": {"weights": [1.0, 0.5]},
    }
    cfg = load_section(data, HighLevelConfig, "f.yaml", "highlevel")
    assert cfg.window.n == 8
    assert cfg.observation.integral
    assert cfg.reward.weights == [1.0, 0.5]


def test_out_of_range_value_names_file_key_and_range():
    with pytest.raises(
        ConfigError, match=r"f.yaml: highlevel.window.n: 0 is out of range; allowed \[1, 64\]"
    ):
        load_section({"window": {"n": 0}}, HighLevelConfig, "f.yaml", "highlevel")


def test_unknown_key_lists_the_allowed_keys():
    with pytest.raises(ConfigError, match="unknown key; allowed keys: advance_distance, n"):
        load_section({"size": 3}, WindowConfig, "f.yaml")


def test_reset_mode_must_be_one_of_the_choices():
    with pytest.raises(ConfigError, match="not one of reset, decay"):
        load_section({"ic_reset_mode": "zero"}, ObservationConfig, "f.yaml")


def test_negative_reward_weight_is_refused_on_load():
    with pytest.raises(ConfigError, match=r"reward.weights\[1\]"):
        load_section({"reward": {"weights": [1.0, -1.0]}}, HighLevelConfig, "f.yaml")
