"""Reward eq. 7: r = -sum_i k_i (x_i^2 + y_i^2), weights positive and non-increasing."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.reward import Reward, RewardConfig, reward_weights
from typedconfig import ConfigError


def test_reward_with_explicit_weights_matches_hand_computation():
    reward = Reward(RewardConfig(weights=[1.0, 0.5, 0.25]), n_points=3)
    window = np.array([[0.1, 0.0], [0.2, 0.1], [0.0, -0.3]])
    # -(1 * 0.01 + 0.5 * (0.04 + 0.01) + 0.25 * 0.09) = -(0.01 + 0.025 + 0.0225)
    assert reward(window) == pytest.approx(-0.0575)


def test_reward_is_zero_when_every_point_is_at_the_robot():
    assert Reward(n_points=4)(np.zeros((4, 2))) == 0.0


def test_geometric_weights_decay_from_k1():
    k = reward_weights(RewardConfig(k1=2.0, decay=0.5), 4)
    np.testing.assert_allclose(k, [2.0, 1.0, 0.5, 0.25])


def test_default_reward_matches_geometric_formula_by_hand():
    window = np.array([[0.1, 0.1], [0.2, 0.0]])
    # k = (1, 0.7): -(1 * 0.02 + 0.7 * 0.04)
    assert Reward(n_points=2)(window) == pytest.approx(-0.048)


def test_increasing_weights_are_refused():
    with pytest.raises(ConfigError, match=r"weights\[2\]"):
        reward_weights(RewardConfig(weights=[1.0, 0.5, 0.6]), 3)


def test_non_positive_weights_are_refused():
    with pytest.raises(ConfigError, match=r"weights\[1\].*> 0"):
        reward_weights(RewardConfig(weights=[1.0, 0.0]), 2)


def test_weights_must_match_the_window_size():
    with pytest.raises(ConfigError, match="one weight per window point: 5, got 2"):
        reward_weights(RewardConfig(weights=[1.0, 0.5]), 5)


def test_lateral_weight_scales_only_the_y_terms():
    w = np.array([[0.1, 0.02], [0.2, -0.03]])
    cfg = RewardConfig(weights=[1.0, 0.5], lateral_weight=8.0)
    expected = -(1.0 * (0.1**2 + 8 * 0.02**2) + 0.5 * (0.2**2 + 8 * 0.03**2))
    assert Reward(cfg, 2)(w) == pytest.approx(expected)


def test_lateral_weight_one_is_the_papers_eq_7():
    w = np.array([[0.1, 0.02], [0.2, -0.03]])
    plain = Reward(RewardConfig(weights=[1.0, 0.5]), 2)(w)
    assert plain == pytest.approx(-(0.1**2 + 0.02**2 + 0.5 * (0.2**2 + 0.03**2)))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-5.0, 5.0), min_size=10, max_size=10),
    st.floats(0.1, 10.0),
)
def test_the_reward_of_a_flat_window_is_eq_7_of_the_array(flat, lateral):
    reward = Reward(RewardConfig(lateral_weight=lateral), n_points=5)
    w = np.array(flat).reshape(5, 2)
    want = -float(reward.weights @ (w[:, 0] ** 2 + lateral * w[:, 1] ** 2))
    assert reward.of_flat(flat) == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert reward(w) == reward.of_flat(flat)


def test_a_window_of_the_wrong_size_is_refused_naming_its_shape():
    with pytest.raises(ValueError, match=r"\(5, 2\), got \(4, 2\)"):
        Reward(n_points=5)(np.zeros((4, 2)))
