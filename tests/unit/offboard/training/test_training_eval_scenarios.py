"""The periodic evaluation's scenarios: the named ones and the validation set as a group."""

import pytest

from offboard.path_generator import validation_scenarios
from offboard.simulated_config import load_simulated_config
from offboard.training.train import VALIDATION_GROUP, _checked_scenarios, expand_scenarios


def test_the_validation_group_expands_into_every_validation_path_in_order():
    names = expand_scenarios(("straight", VALIDATION_GROUP))
    assert names == ("straight", *(v.name for v in validation_scenarios()))


def test_a_scenario_named_twice_is_evaluated_once():
    assert expand_scenarios(("straight", "straight")) == ("straight",)


def test_each_validation_scenario_has_its_path_and_manifest_start():
    scenarios = _checked_scenarios(
        load_simulated_config().highlevel, expand_scenarios(("validation",))
    )
    for v in validation_scenarios():
        path, offset, yaw = scenarios[v.name]
        assert (offset, yaw) == (v.start_offset_m, v.start_yaw_rad)
        assert path.length > 1.0


def test_an_unknown_scenario_is_refused_with_the_known_names():
    with pytest.raises(ValueError, match=r"unknown evaluation scenario \['sine'\].*validation"):
        _checked_scenarios(load_simulated_config().highlevel, ("sine",))
