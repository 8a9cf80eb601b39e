"""Mirrored replay: the reflection of a transition about the robot's sagittal plane."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from offboard.training.buffer import (
    MirroredReplayBuffer,
    mirror_action,
    mirror_indices,
    mirror_observation,
)

finite = st.floats(-10, 10, allow_nan=False)


def test_mirror_negates_the_window_y_and_the_y_integral_only():
    assert mirror_indices(5, integral=True) == [1, 3, 5, 7, 9, 11]
    assert mirror_indices(5, integral=False) == [1, 3, 5, 7, 9]
    obs = np.arange(12, dtype=np.float32)
    m = mirror_observation(obs, mirror_indices(5, True))
    np.testing.assert_array_equal(m[0::2], obs[0::2])
    np.testing.assert_array_equal(m[1::2], -obs[1::2])


def test_mirror_swaps_the_strides_and_negates_the_spine():
    np.testing.assert_array_equal(mirror_action(np.array([0.2, -0.5, 0.7])), [-0.5, 0.2, -0.7])


@given(arrays(np.float64, 3, elements=finite), arrays(np.float64, 12, elements=finite))
def test_mirroring_twice_is_the_identity(a, o):
    idx = mirror_indices(5, True)
    np.testing.assert_array_equal(mirror_action(mirror_action(a)), a)
    np.testing.assert_array_equal(mirror_observation(mirror_observation(o, idx), idx), o)


def test_buffer_stores_each_transition_and_its_mirror():
    obs_space = spaces.Box(-np.inf, np.inf, (4,), np.float32)
    act_space = spaces.Box(-1, 1, (3,), np.float32)
    buf = MirroredReplayBuffer(16, obs_space, act_space, device="cpu", mirror_y=[1, 3])
    o = np.array([[1.0, 2.0, 3.0, 4.0]], np.float32)
    a = np.array([[0.1, 0.9, 0.5]], np.float32)
    buf.add(o, o + 1, a, np.array([-0.3]), np.array([False]), [{}])
    assert buf.size() == 2
    np.testing.assert_array_equal(buf.observations[1, 0], [1.0, -2.0, 3.0, -4.0])
    np.testing.assert_allclose(buf.actions[1, 0], [0.9, 0.1, -0.5], rtol=1e-6)
    assert buf.rewards[1, 0] == pytest.approx(-0.3)
