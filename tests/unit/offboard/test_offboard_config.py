"""The offboard config tree: one file, typed sections, errors that name the file, key and range."""

from pathlib import Path

import pytest
import yaml

from offboard.config import (
    DEFAULT_CONFIG,
    HighLevelConfig,
    OffboardConfig,
    load_offboard_config,
)
from offboard.controllers import controller_from_config, register_controller
from offboard.controllers.base import Controller
from offboard.controllers.pi import PIConfig, PIController
from offboard.controllers.pure_pursuit import PurePursuitConfig
from offboard.mocap.replay import ReplayConfig
from offboard.observation import ObservationConfig
from offboard.path_manager import WindowConfig
from offboard.simulated_config import load_simulated_config
from typedconfig import ConfigError, load_section, read_yaml
from wire.command import CommandLimits, LocomotionCommand


def _file(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "planner.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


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


# --- the tree ------------------------------------------------------------------------------------


def test_the_shipped_file_loads_as_one_tree():
    cfg = load_offboard_config()
    assert isinstance(cfg, OffboardConfig)
    assert cfg.controllers.section("pi").kp == read_yaml(DEFAULT_CONFIG)["controllers"]["pi"]["kp"]
    assert cfg.offboard.supervisor.corridor_m == 0.5


def test_a_controller_section_is_validated_against_the_config_class_of_its_entry(tmp_path):
    p = _file(tmp_path, {"controllers": {"pure-pursuit": {"lookahead": 99.0}}})
    with pytest.raises(
        ConfigError, match=r"controllers\.pure-pursuit\.lookahead: 99.0 is out of range"
    ) as err:
        load_offboard_config(p)
    assert str(p) in str(err.value)


def test_a_controller_the_file_does_not_name_runs_with_its_defaults(tmp_path):
    cfg = load_offboard_config(_file(tmp_path, {}), robot_id=None)
    assert cfg.controllers.section("pure-pursuit") == PurePursuitConfig()


def test_an_unknown_controller_section_lists_the_known_controllers(tmp_path):
    p = _file(tmp_path, {"controllers": {"mpc": {}}})
    with pytest.raises(ConfigError, match=r"controllers\.mpc: unknown controller 'mpc'.*pi"):
        load_offboard_config(p)


def test_a_learned_policy_takes_no_section_of_its_own(tmp_path):
    p = _file(tmp_path, {"controllers": {"sac": {"kp": 1.0}}})
    with pytest.raises(ConfigError, match=r"controllers\.sac: this controller has no settings"):
        load_offboard_config(p)


def test_the_factory_hands_a_controller_its_section_of_the_tree(tmp_path):
    p = _file(tmp_path, {"controllers": {"pi": {"kp": 0.3}}})
    ctrl = controller_from_config("pi", load_offboard_config(p), CommandLimits())
    assert isinstance(ctrl, PIController)
    assert ctrl.cfg == PIConfig(kp=0.3)


def test_a_registered_controller_gets_the_section_of_the_config_class_it_declares(tmp_path):
    from dataclasses import dataclass

    from typedconfig import bounded

    @dataclass(frozen=True)
    class HoldConfig:
        stride: float = bounded(0.01, 0.0, 0.1)

    class Hold(Controller):
        def act(self, inp):
            return LocomotionCommand(self.cfg.stride, self.cfg.stride, 0.0)

    register_controller("test-hold", Hold, config=HoldConfig)
    p = _file(tmp_path, {"controllers": {"test-hold": {"stride": 0.02}}})
    ctrl = controller_from_config("test-hold", load_offboard_config(p), CommandLimits())
    assert ctrl.cfg == HoldConfig(stride=0.02)


@pytest.mark.parametrize(
    ("section", "key", "new"),
    [
        ("highlevel", "pi", "controllers.pi"),
        ("highlevel", "pure_pursuit", "controllers.pure-pursuit"),
        ("loop", "corridor_m", "offboard.supervisor.corridor_m"),
    ],
)
def test_a_key_of_the_earlier_layout_says_where_it_lives_now(tmp_path, section, key, new):
    p = _file(tmp_path, {section: {key: {} if section == "highlevel" else 0.5}})
    with pytest.raises(
        ConfigError, match=f"{section}.{key}: this key has moved: write it as {new}"
    ):
        load_offboard_config(p)


def test_the_mocap_section_is_typed_by_the_config_class_of_its_source(tmp_path):
    p = _file(tmp_path, {"offboard": {"mocap": {"source": "replay", "replay": {"path": "x"}}}})
    mocap = load_offboard_config(p).offboard.mocap
    assert mocap.source == "replay"
    assert mocap.settings == ReplayConfig(path="x")


def test_a_mocap_section_without_a_source_lists_the_sources(tmp_path):
    p = _file(tmp_path, {"offboard": {"mocap": {"qualisys": {}}}})
    with pytest.raises(ConfigError, match=r"offboard\.mocap\.source: required key is missing"):
        load_offboard_config(p)


def test_the_robot_tree_refuses_the_simulated_mocap_section_and_names_its_loader(tmp_path):
    p = _file(tmp_path, {"sim_mocap": {"noise_m": 0.01}})
    with pytest.raises(ConfigError, match=r"sim_mocap: a section of the simulated runs"):
        load_offboard_config(p)
    assert load_simulated_config(p).sim_mocap.noise_m == 0.01


@pytest.mark.parametrize("name", ["pi", "pure-pursuit"])
def test_a_controller_entry_declares_the_config_class_its_controller_is_built_with(name):
    from offboard.controllers import CONTROLLERS, controller_class

    assert CONTROLLERS.config_class(name) is controller_class(name).config_class


@pytest.mark.parametrize("name", ["push", "qualisys", "motioncapture", "replay", "sim"])
def test_a_mocap_source_entry_declares_the_config_class_its_source_is_built_with(name):
    from offboard.mocap.base import SOURCES, source_class

    assert SOURCES.config_class(name) is source_class(name).config_class


def test_a_simulated_run_stands_two_seconds_before_its_first_step_by_default():
    assert load_simulated_config().sim_start.stand_s == 2.0


def test_a_negative_stand_time_names_the_key_and_range(tmp_path: Path):
    with pytest.raises(ConfigError, match=r"sim_start\.stand_s.*\[0"):
        load_simulated_config(_file(tmp_path, {"sim_start": {"stand_s": -1.0}}))
