"""The shipped policies load with the default planner config and resolve by name (no torch)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from offboard.controllers import controller_from_config
from offboard.controllers.onnx_policy import (
    POLICY_DIR,
    OnnxPolicy,
    SacIcPaperPolicy,
    SacIcPolicy,
    SacPolicy,
)
from offboard.simulated_config import load_simulated_config
from wire.command import CommandLimits

# The shipped SAC-IC compensates with its prior's integral action (pure pursuit with integral,
# policies/README.md); the paper's configuration reads the eq. 4-5 sums in its observation.
SHIPPED = [
    ("sac", SacPolicy, False),
    ("sac-ic", SacIcPolicy, False),
    ("sac-ic-paper", SacIcPaperPolicy, True),
]


@pytest.mark.parametrize(
    ("name", "prior"), [("sac", "pure-pursuit"), ("sac-ic", "pure-pursuit-integral")]
)
def test_the_shipped_sac_ic_differs_from_its_ablation_by_its_priors_integral(name, prior):
    ctrl = controller_from_config(name, load_simulated_config(), CommandLimits())
    assert ctrl.metadata["prior"] == prior
    assert ctrl.metadata["observation_version"] == "3"


@pytest.mark.parametrize("name", ["sac", "sac-ic"])
def test_the_shipped_residual_policies_were_trained_over_the_calibrated_turn(name):
    # Their priors steer by the robot's turning calibration, as the classical pure pursuit does.
    cfg = load_simulated_config()
    ctrl = controller_from_config(name, cfg, CommandLimits())
    trained = json.loads(ctrl.metadata["prior_config"])["stride_per_curvature"]
    assert trained == cfg.controllers.section("pure-pursuit").stride_per_curvature


def test_the_shipped_sac_ic_was_trained_over_the_turning_gain_the_planner_runs():
    # Its prior adapts the turn to the curvature (PursuitIntegralConfig.adaptation_gain); the
    # file records the gain, so the robot runs the prior the network was trained over.
    cfg = load_simulated_config()
    ctrl = controller_from_config("sac-ic", cfg, CommandLimits())
    trained = json.loads(ctrl.metadata["prior_config"])["adaptation_gain"]
    assert trained == cfg.controllers.section("pure-pursuit-integral").adaptation_gain > 0.0
    assert ctrl.prior.cfg.adaptation_gain == trained


def test_sac_ic_and_its_ablation_share_every_pure_pursuit_setting():
    cfg = load_simulated_config()
    sac, sac_ic = (
        json.loads(controller_from_config(n, cfg, CommandLimits()).metadata["prior_config"])
        for n in ("sac", "sac-ic")
    )
    assert {k: sac_ic[k] for k in sac} == sac


@pytest.mark.parametrize(("name", "cls", "integral"), SHIPPED)
def test_shipped_policy_resolves_by_name_and_matches_the_default_config(name, cls, integral):
    assert (POLICY_DIR / f"{name}.onnx").is_file(), f"policies/{name}.onnx must be shipped"
    ctrl = controller_from_config(name, load_simulated_config(), CommandLimits())
    assert isinstance(ctrl, cls)
    assert ctrl.observation_integral is integral


@pytest.mark.parametrize(("name", "cls", "integral"), SHIPPED)
def test_shipped_policy_commands_stay_inside_the_limits(name, cls, integral):
    assert (POLICY_DIR / f"{name}.onnx").is_file(), f"policies/{name}.onnx must be shipped"
    ctrl: OnnxPolicy = cls(load_simulated_config(), CommandLimits())
    size = int(ctrl.metadata["observation_size"])
    obs = np.random.default_rng(0).normal(0, 2, (64, size))
    a = ctrl.actions(obs)
    assert a.shape == (64, 3)
    # A residual policy's output is the correction of its prior's command.
    out = "residual" if ctrl.prior is not None else "action"
    low = np.array(json.loads(ctrl.metadata[f"{out}_low"]))
    high = np.array(json.loads(ctrl.metadata[f"{out}_high"]))
    assert np.all(a >= low - 1e-6) and np.all(a <= high + 1e-6)
