"""ONNX export and the ONNX controller: golden torch-vs-onnxruntime actions, metadata checks."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import onnx
import pytest

from offboard.controllers import controller_from_config
from offboard.controllers.onnx_policy import (
    OnnxPolicy,
    PolicyMismatchError,
    read_metadata,
)
from offboard.simulated_config import load_simulated_config
from offboard.training.env import ActionRanges, EpisodeConfig, SalamanderPathEnv
from offboard.training.export import export_actor, record_observations, torch_actions
from wire.command import CommandLimits

ACTIONS = ActionRanges()


@pytest.fixture(scope="module")
def cfg():
    return load_simulated_config()


def untrained_sac(env):
    """A fresh Table I SAC model (SB3, CPU, one thread) on the env's spaces."""
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    return SAC(
        "MlpPolicy",
        env,
        buffer_size=100,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [32, 32, 32], "activation_fn": torch.nn.ReLU},
    )


@pytest.fixture(scope="module")
def tiny(cfg, tmp_path_factory):
    """A fresh (untrained) Table I SAC model on the env's spaces, its export and recorded obs."""
    import torch

    torch.set_num_threads(1)
    env = SalamanderPathEnv(
        cfg, integral=True, seed=1, episode=EpisodeConfig(path_length_m=[0.5, 0.5], max_steps=30)
    )
    try:
        model = untrained_sac(env)
        recorded = record_observations(env, 25, seed=4)
    finally:
        env.close()
    path = export_actor(
        model,
        tmp_path_factory.mktemp("policy") / "tiny.onnx",
        cfg,
        True,
        ACTIONS,
        {"training_command": "test"},
    )
    return model, path, recorded


def test_onnxruntime_actions_match_the_torch_model_to_1e5(cfg, tiny):
    model, path, observations = tiny
    ctrl = OnnxPolicy(cfg, CommandLimits(), path=path)
    # Observations the env produced, plus random ones that drive the tanh into saturation.
    rng = np.random.default_rng(0)
    obs = np.vstack((observations, rng.normal(0, 3, (20, observations.shape[1])))).astype(
        np.float32
    )
    np.testing.assert_allclose(ctrl.actions(obs), torch_actions(model, obs, ACTIONS), atol=1e-5)


def test_exported_file_is_self_contained_with_dynamic_batch_and_opset_17(tiny):
    _model, path, _obs = tiny
    proto = onnx.load(str(path))
    assert not list(path.parent.glob("*.data"))
    assert max(o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")) >= 17
    dim0 = proto.graph.input[0].type.tensor_type.shape.dim[0]
    assert dim0.dim_param and not dim0.dim_value


def test_metadata_carries_the_interface_and_provenance(cfg, tiny):
    meta = read_metadata(tiny[1])
    assert meta["integral"] == "true"
    assert meta["window_n"] == str(cfg.highlevel.window.n)
    assert json.loads(meta["action_low"]) == [float(v) for v in ACTIONS.low]
    assert json.loads(meta["action_high"]) == [float(v) for v in ACTIONS.high]
    names = [f["name"] for f in json.loads(meta["observation_layout"])]
    assert names[:2] == ["x1", "y1"] and names[-2:] == ["sum_x1", "sum_y1"]
    for key in (
        "control_period_s",
        "point_spacing_m",
        "integral_settings",
        "observation_version",
        "format_version",
        "git_commit",
        "training_command",
    ):
        assert key in meta


def test_the_controller_declares_it_needs_the_integral_observation(cfg, tiny):
    assert OnnxPolicy(cfg, CommandLimits(), path=tiny[1]).observation_integral is True


def test_a_window_size_mismatch_is_refused_naming_the_field_and_both_values(cfg, tiny):
    other = replace(
        cfg, highlevel=replace(cfg.highlevel, window=replace(cfg.highlevel.window, n=7))
    )
    with pytest.raises(PolicyMismatchError, match=r"window_n.*trained with 5.*gives 7"):
        OnnxPolicy(other, CommandLimits(), path=tiny[1])


def test_a_control_period_mismatch_is_refused(cfg, tiny):
    other = replace(cfg, loop=replace(cfg.loop, control_period_s=0.2))
    with pytest.raises(PolicyMismatchError, match="control_period_s"):
        OnnxPolicy(other, CommandLimits(), path=tiny[1])


def test_an_integral_scale_mismatch_is_refused(cfg, tiny):
    obs = replace(cfg.highlevel.observation, ic_scale=0.5)
    other = replace(cfg, highlevel=replace(cfg.highlevel, observation=obs))
    with pytest.raises(PolicyMismatchError, match="integral_settings"):
        OnnxPolicy(other, CommandLimits(), path=tiny[1])


def test_action_ranges_beyond_the_command_limits_are_refused(cfg, tiny):
    with pytest.raises(PolicyMismatchError, match="l_left"):
        OnnxPolicy(cfg, CommandLimits(stride_max=0.05), path=tiny[1])


def test_a_file_without_policy_metadata_is_refused(cfg, tiny, tmp_path):
    proto = onnx.load(str(tiny[1]))
    del proto.metadata_props[:]
    bare = tmp_path / "bare.onnx"
    onnx.save(proto, str(bare))
    with pytest.raises(PolicyMismatchError, match="no policy metadata"):
        OnnxPolicy(cfg, CommandLimits(), path=bare)


def test_eval_resolves_a_path_to_an_onnx_file(cfg, tiny):
    ctrl = controller_from_config(str(tiny[1]), cfg, CommandLimits())
    assert isinstance(ctrl, OnnxPolicy)


RESIDUAL = ActionRanges.for_prior("pure-pursuit", CommandLimits())


@pytest.fixture(scope="module")
def residual(cfg, tmp_path_factory):
    """An untrained residual policy over pure pursuit, its export and an env after reset."""
    import torch

    torch.set_num_threads(1)
    env = SalamanderPathEnv(
        cfg,
        integral=True,
        seed=2,
        episode=EpisodeConfig(path_length_m=[0.5, 0.5], max_steps=30),
        actions=RESIDUAL,
    )
    model = untrained_sac(env)
    path = export_actor(model, tmp_path_factory.mktemp("policy") / "res.onnx", cfg, True, RESIDUAL)
    env.reset(seed=5)
    yield model, path, env
    env.close()


def test_a_residual_policy_records_its_prior_and_the_correction_bounds(cfg, residual):
    meta = read_metadata(residual[1])
    assert meta["prior"] == "pure-pursuit"
    settings = json.loads(meta["prior_config"])
    assert settings["lookahead"] == cfg.controllers.section("pure-pursuit").lookahead
    assert json.loads(meta["residual_high"]) == [0.02, 0.02, 0.1]
    assert json.loads(meta["action_high"]) == [float(v) for v in RESIDUAL.high]


def test_a_residual_policy_outputs_corrections_as_the_torch_model(residual):
    model, path, env = residual
    ctrl = OnnxPolicy(load_simulated_config(), CommandLimits(), path=path)
    obs = np.random.default_rng(1).normal(0, 3, (20, env.observation_space.shape[0]))
    got = ctrl.actions(obs.astype(np.float32))
    np.testing.assert_allclose(got, torch_actions(model, obs, RESIDUAL), atol=1e-5)
    assert np.all(np.abs(got) <= RESIDUAL.policy_high + 1e-6)


def test_a_residual_policy_commands_pure_pursuit_plus_its_correction(cfg, residual):
    from offboard.controllers.pure_pursuit import PurePursuitController
    from offboard.controllers.residual import add_residual

    _model, path, env = residual
    inp = env.agent.last_input
    assert inp is not None
    ctrl = OnnxPolicy(cfg, CommandLimits(), path=path)
    prior = PurePursuitController(cfg.controllers.section("pure-pursuit"), CommandLimits())
    correction = ctrl.actions(np.asarray(inp.observation, np.float32))[0]
    want = add_residual(prior.act(inp), correction, RESIDUAL.low, RESIDUAL.high)
    assert ctrl.act(inp) == want


def test_the_env_walks_pure_pursuits_command_for_a_zero_correction(cfg, residual):
    from offboard.controllers.pure_pursuit import PurePursuitController

    env = residual[2]
    prior = PurePursuitController(cfg.controllers.section("pure-pursuit"), CommandLimits())
    pp = prior.act(env.agent.last_input)
    assert RESIDUAL.low[0] <= min(pp.left, pp.right) and max(pp.left, pp.right) <= RESIDUAL.high[0]
    assert env.command_for(np.zeros(3, np.float32)) == pp


def test_a_residual_policy_that_corrects_nothing_walks_as_pure_pursuit(cfg, residual, tmp_path):
    import torch

    from offboard.controllers.pure_pursuit import PurePursuitController
    from offboard.evaluation import run_episode, start_beside
    from offboard.paths import make_path
    from offboard.training.backends import torch_actor
    from simulation.lockstep import LockstepRobot

    actor = torch_actor(residual[0])
    with torch.no_grad():
        actor.mu.weight.zero_()  # tanh(0) is the middle of the correction's box: zero
        actor.mu.bias.zero_()
    path = export_actor(residual[0], tmp_path / "zero.onnx", cfg, True, RESIDUAL, actor=actor)
    line = make_path("straight", cfg.highlevel.path.spacing, cfg.highlevel.path)
    results = []
    for make in (
        lambda limits: OnnxPolicy(cfg, limits, path=path),
        lambda limits: PurePursuitController(cfg.controllers.section("pure-pursuit"), limits),
    ):
        with LockstepRobot("salamander") as sim:
            ctrl = make(sim.controller.limits)
            start = start_beside(line, 0.1, 0.0)
            results.append(run_episode(sim, line, ctrl, cfg, 0, start, seconds_max=15.0))
    learned, classical = results
    np.testing.assert_array_equal(learned.commands, classical.commands)
    np.testing.assert_array_equal(learned.xy, classical.xy)


@pytest.mark.parametrize(
    ("key", "value", "why"),
    [
        ("action_low", "[0.0, 0.0", "JSON list of 3 finite numbers"),
        ("action_high", "[0.08, 0.08]", "JSON list of 3 finite numbers"),
        ("action_low", '["a", 0.0, -0.1]', "JSON list of 3 finite numbers"),
        ("action_high", "[0.08, NaN, 0.1]", "JSON list of 3 finite numbers"),
        ("action_low", "[0.08, 0.0, 0.2]", "exceeds high"),
    ],
)
def test_a_broken_action_range_in_the_file_is_refused_naming_the_key(
    cfg, tiny, tmp_path, key, value, why
):
    proto = onnx.load(str(tiny[1]))
    for prop in proto.metadata_props:
        if prop.key == key:
            prop.value = value
    broken = tmp_path / "broken.onnx"
    onnx.save(proto, str(broken))
    with pytest.raises(PolicyMismatchError, match=why) as exc:
        OnnxPolicy(cfg, CommandLimits(), path=broken)
    assert "action_" in str(exc.value)


def test_a_policy_over_pursuit_with_integral_restarts_its_priors_integral_every_run(cfg, tmp_path):
    import torch

    from offboard.controllers.pursuit_integral import PursuitIntegralController
    from offboard.evaluation import run_episode, start_beside
    from offboard.paths import make_path
    from offboard.training.backends import torch_actor
    from simulation.lockstep import LockstepRobot

    ranges = ActionRanges.for_prior("pure-pursuit-integral", CommandLimits())
    torch.set_num_threads(1)
    env = SalamanderPathEnv(cfg, integral=False, episode=EpisodeConfig(max_steps=5), actions=ranges)
    model = untrained_sac(env)
    env.close()
    actor = torch_actor(model)
    with torch.no_grad():
        actor.mu.weight.zero_()  # a zero correction: the policy walks as its prior
        actor.mu.bias.zero_()
    path = export_actor(model, tmp_path / "zero.onnx", cfg, False, ranges, actor=actor)
    assert read_metadata(path)["prior"] == "pure-pursuit-integral"
    line = make_path("straight", cfg.highlevel.path.spacing, cfg.highlevel.path)
    section = cfg.controllers.section("pure-pursuit-integral")
    with LockstepRobot("salamander") as sim:
        policy = OnnxPolicy(cfg, sim.controller.limits, path=path)
        start = start_beside(line, 0.05, 0.0)
        runs = [run_episode(sim, line, policy, cfg, 0, start, seconds_max=10.0) for _ in range(2)]
        assert abs(policy.prior.integral) > 0.0  # the offset was summed
        classical = PursuitIntegralController(section, sim.controller.limits)
        want = run_episode(sim, line, classical, cfg, 0, start, seconds_max=10.0)
    for run in runs:
        np.testing.assert_array_equal(run.commands, want.commands)
