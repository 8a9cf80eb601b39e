"""Residual control: the correction added to the prior's command, inside the command box."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from offboard.controllers.pure_pursuit import PurePursuitConfig
from offboard.controllers.pursuit_integral import PursuitIntegralConfig
from offboard.controllers.residual import add_residual, prior_from_metadata, prior_metadata
from typedconfig import ConfigError
from wire.command import CommandLimits, LocomotionCommand

LOW = (0.0, 0.0, -0.1)
HIGH = (0.08, 0.08, 0.1)
finite = st.floats(-1.0, 1.0, allow_nan=False)
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)


def test_a_correction_inside_the_box_is_added_as_it_is():
    cmd = add_residual(LocomotionCommand(0.05, 0.06, 0.0), (0.01, -0.02, 0.05), LOW, HIGH)
    assert (cmd.left, cmd.right, cmd.spine) == pytest.approx((0.06, 0.04, 0.05))


def test_a_zero_correction_gives_the_prior_command():
    prior = LocomotionCommand(0.061, 0.049, 0.02)
    assert add_residual(prior, (0.0, 0.0, 0.0), LOW, HIGH) == prior


def test_strides_past_the_top_shift_together_and_keep_the_turn():
    cmd = add_residual(LocomotionCommand(0.07, 0.05, 0.0), (0.02, 0.02, 0.0), LOW, HIGH)
    assert (cmd.left, cmd.right) == pytest.approx((0.08, 0.06))


def test_a_non_finite_correction_counts_as_zero():
    prior = LocomotionCommand(0.06, 0.06, 0.0)
    cmd = add_residual(prior, (float("nan"), float("inf"), float("-inf")), LOW, HIGH)
    assert cmd == prior


@given(
    st.tuples(finite, finite, finite),
    st.tuples(anything, anything, anything),
)
def test_the_command_is_always_inside_the_box(prior, residual):
    cmd = add_residual(LocomotionCommand(*prior), residual, LOW, HIGH)
    assert LOW[0] <= cmd.left <= HIGH[0]
    assert LOW[1] <= cmd.right <= HIGH[1]
    assert LOW[2] <= cmd.spine <= HIGH[2]


def test_the_prior_is_rebuilt_from_the_metadata_it_recorded():
    cfg = PurePursuitConfig(lookahead=0.25)
    prior = prior_from_metadata(prior_metadata("pure-pursuit", cfg), CommandLimits(), "p.onnx")
    assert prior is not None and prior.cfg == cfg


def test_a_file_written_before_the_turning_gain_runs_its_prior_without_it():
    old = {"lookahead": 0.3, "integral_gain": 20.0}  # what such a file records
    meta = {"prior": "pure-pursuit-integral", "prior_config": json.dumps(old)}
    prior = prior_from_metadata(meta, CommandLimits(), "p.onnx")
    assert prior.cfg.adaptation_gain == 0.0
    new = prior_metadata("pure-pursuit-integral", PursuitIntegralConfig())
    assert prior_from_metadata(new, CommandLimits(), "p.onnx").cfg.adaptation_gain == 30.0


def test_a_huge_correction_saturates_like_the_box_edge():
    cmd = add_residual(LocomotionCommand(0.0, 0.0, 0.0), (9e307, 9e307, 0.0), LOW, HIGH)
    assert (cmd.left, cmd.right) == pytest.approx((HIGH[0], HIGH[1]), abs=1e-12)


def test_a_policy_without_a_prior_has_none():
    assert prior_from_metadata({}, CommandLimits(), "p.onnx") is None


def test_an_unknown_prior_is_refused_naming_it():
    with pytest.raises(ConfigError, match=r"prior.*'stanley'"):
        prior_from_metadata({"prior": "stanley"}, CommandLimits(), "p.onnx")


def test_prior_settings_its_config_refuses_are_named():
    meta = {"prior": "pure-pursuit", "prior_config": json.dumps({"lookahead": -1.0})}
    with pytest.raises(ConfigError, match=r"prior_config\.lookahead"):
        prior_from_metadata(meta, CommandLimits(), "p.onnx")


def test_missing_prior_settings_are_refused():
    with pytest.raises(ConfigError, match="prior_config"):
        prior_from_metadata({"prior": "pure-pursuit"}, CommandLimits(), "p.onnx")
