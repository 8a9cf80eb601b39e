"""SalamanderPathEnv: Gymnasium API, action scaling, spaces, episode rules, randomization config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.simulated_config import load_simulated_config
from offboard.training.env import (
    ActionRanges,
    EpisodeConfig,
    SalamanderPathEnv,
    scale_action,
)
from offboard.training.randomization import SHIPPED, DomainRandomization
from typedconfig import ConfigError
from wire.command import CommandLimits

SHORT = EpisodeConfig(path_length_m=[0.4, 0.6], max_steps=40)


@pytest.fixture(scope="module")
def env():
    e = SalamanderPathEnv(
        load_simulated_config(), integral=True, randomize=SHIPPED, seed=3, episode=SHORT
    )
    yield e
    e.close()


def test_env_passes_the_gymnasium_env_checker(env):
    from gymnasium.utils.env_checker import check_env

    check_env(env, skip_render_check=True)


def test_observation_has_the_integral_terms_only_for_sac_ic():
    cfg = load_simulated_config()
    e = SalamanderPathEnv(cfg, integral=False, episode=SHORT)
    try:
        obs, _ = e.reset(seed=0)
        assert obs.shape == (2 * cfg.highlevel.window.n,)
        assert e.observation_space.contains(obs)
    finally:
        e.close()


def test_action_corners_map_to_the_range_bounds():
    r = ActionRanges(stride=[0.0, 0.08], spine=[-0.3, 0.3])
    lo = scale_action(np.array([-1.0, -1.0, -1.0]), r)
    hi = scale_action(np.array([1.0, 1.0, 1.0]), r)
    mid = scale_action(np.zeros(3), r)
    assert (lo.left, lo.right, lo.spine) == (0.0, 0.0, -0.3)
    assert (hi.left, hi.right, hi.spine) == pytest.approx((0.08, 0.08, 0.3))
    assert (mid.left, mid.spine) == pytest.approx((0.04, 0.0))


def test_default_learning_ranges_are_forward_strides_and_a_small_spine_offset():
    r = ActionRanges()
    assert r.stride == [0.0, 0.08]
    assert r.spine == [-0.1, 0.1]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3))
def test_scaled_action_is_always_inside_the_ranges(a):
    r = ActionRanges()
    cmd = scale_action(np.array(a), r)
    for v in (cmd.left, cmd.right, cmd.spine):
        assert math.isfinite(v)
    assert r.stride[0] <= cmd.left <= r.stride[1]
    assert r.stride[0] <= cmd.right <= r.stride[1]
    assert r.spine[0] <= cmd.spine <= r.spine[1]


def test_action_ranges_outside_the_command_limits_are_refused():
    with pytest.raises(ConfigError, match="stride"):
        ActionRanges(stride=[0.0, 0.15]).check_inside(CommandLimits())
    with pytest.raises(ConfigError, match="spine"):
        ActionRanges(spine=[-0.5, 0.5]).check_inside(CommandLimits())


def test_a_residual_box_without_room_is_refused_naming_it():
    with pytest.raises(ConfigError, match=r"residual: must be \[stride, spine\], both > 0"):
        ActionRanges(prior="pure-pursuit", residual=[0.0, 0.1])


def test_an_unknown_prior_of_the_action_ranges_is_refused_naming_the_choices():
    with pytest.raises(ConfigError, match="prior: must be one of none, pure-pursuit"):
        ActionRanges(prior="stanley")


def test_a_randomization_range_with_low_above_high_is_refused():
    with pytest.raises(ConfigError, match="friction_scale"):
        DomainRandomization(friction_scale=[1.2, 0.8])


def test_episode_is_truncated_at_the_step_limit(env):
    env.reset(seed=1)
    for _ in range(SHORT.max_steps):
        _obs, _r, terminated, truncated, info = env.step(np.array([-1.0, -1.0, 0.0]))  # stand
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["reason"] == "timeout"


def test_rewards_are_eq7_of_the_window_and_never_positive(env):
    env.reset(seed=2)
    for _ in range(5):
        _obs, r, terminated, truncated, _info = env.step(env.action_space.sample())
        assert r <= 0.0
        if terminated or truncated:
            break


def test_same_seed_gives_the_same_episode():
    cfg = load_simulated_config()
    runs = []
    for _ in range(2):
        e = SalamanderPathEnv(cfg, integral=True, randomize=SHIPPED, seed=5, episode=SHORT)
        try:
            obs, _ = e.reset(seed=11)
            o2, *_ = e.step(np.array([0.5, 0.2, 0.1]))
            runs.append(np.concatenate((obs, o2)))
        finally:
            e.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_spine_offset_randomization_gives_all_spine_servos_one_residual_per_episode():
    from offboard.training.randomization import apply_dynamics

    e = SalamanderPathEnv(load_simulated_config(), integral=True, randomize=SHIPPED, seed=5)
    try:
        drv = e.sim.driver
        spine = [drv.joint_names.index(j) for j in drv.robot.spec.spine]
        seen = []
        for seed in range(3):
            apply_dynamics(drv, SHIPPED, np.random.default_rng(seed))
            offsets = drv._offset  # the injected calibration error, by design not in the API
            assert np.all(offsets[spine] == offsets[spine[0]])
            assert abs(offsets[spine[0]]) <= SHIPPED.spine_offset_rad[1]
            assert np.count_nonzero(offsets) == len(spine)
            seen.append(offsets[spine[0]])
        assert len(set(seen)) == 3
    finally:
        e.close()


def test_nominal_randomization_leaves_the_servos_calibrated():
    from offboard.training.randomization import NOMINAL, apply_dynamics

    e = SalamanderPathEnv(load_simulated_config(), integral=False, seed=5)
    try:
        apply_dynamics(e.sim.driver, NOMINAL, np.random.default_rng(0))
        assert not e.sim.driver._offset.any()
    finally:
        e.close()


def test_the_env_steps_through_the_offboard_services_high_level_step(monkeypatch):
    from offboard.step import HighLevelStep

    calls = []
    real = HighLevelStep.step

    def spy(self, *args, **kwargs):
        calls.append(self)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(HighLevelStep, "step", spy)
    e = SalamanderPathEnv(load_simulated_config(), integral=True, episode=SHORT)
    try:
        e.reset(seed=0)
        assert isinstance(e.loop.highlevel, HighLevelStep)
        before = len(calls)
        for _ in range(3):
            e.step(np.zeros(3, np.float32))
        assert len(calls) - before == 3
        assert set(calls) == {e.loop.highlevel}
    finally:
        e.close()


def test_the_learner_sits_in_the_controllers_place_of_the_step():
    from offboard.training.env import AgentController

    e = SalamanderPathEnv(load_simulated_config(), integral=False, episode=SHORT)
    try:
        e.reset(seed=0)
        assert isinstance(e.loop.highlevel.controller, AgentController)
        cmd = e.command_for(np.ones(3, np.float32))
        assert e.agent.command == cmd
    finally:
        e.close()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3))
def test_scaled_action_equals_clipping_and_scaling_the_array(a):
    r = ActionRanges()
    clipped = np.clip(np.nan_to_num(np.array(a, dtype=float), nan=0.0), -1.0, 1.0)
    want = r.low + 0.5 * (clipped + 1.0) * (r.high - r.low)
    cmd = scale_action(np.array(a), r)
    assert (cmd.left, cmd.right, cmd.spine) == tuple(want.tolist())


def test_a_new_episode_starts_the_priors_integral_from_zero():
    ranges = ActionRanges.for_prior("pure-pursuit-integral", CommandLimits())
    env = SalamanderPathEnv(
        integral=False, seed=3, episode=EpisodeConfig(start_offset_m=0.05), actions=ranges
    )
    env.reset(seed=1)
    for _ in range(30):
        env.step(np.zeros(3, np.float32))
    assert env.prior.integral != 0.0
    env.reset(seed=2)
    assert env.prior.integral == 0.0
    env.close()
