"""The clamp from a previous target outside the limits: inwards only, never faster than the rate."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.clamp import JointClamp
from hal.robot import load_robot

ROBOT = load_robot("salamander")
CLAMP = JointClamp(ROBOT.joint_names, ROBOT.lower, ROBOT.upper, ROBOT.max_speed)
DT = 0.005


def outside_distance(q: np.ndarray) -> np.ndarray:
    return np.maximum(ROBOT.lower - q, 0.0) + np.maximum(q - ROBOT.upper, 0.0)


vectors = st.lists(
    st.floats(-8.0, 8.0, allow_nan=False), min_size=len(ROBOT.joint_names), max_size=19
).map(np.array)


@settings(max_examples=500, deadline=None)
@given(previous=vectors, target=vectors)
def test_no_write_moves_further_out_or_faster_than_the_rate_limit(previous, target):
    out = CLAMP.apply(target, previous, DT).targets
    assert np.all(np.abs(out - previous) <= ROBOT.max_speed * DT + 1e-12)
    assert np.all(outside_distance(out) <= outside_distance(previous) + 1e-12)


def test_a_joint_outside_its_limits_follows_a_slow_target_inwards():
    knee = ROBOT.index("LF_knee")
    previous = np.clip(np.zeros(19), ROBOT.lower, ROBOT.upper)
    previous[knee] = -0.25
    target = previous.copy()
    target[knee] = -0.24  # slower than the rate limit, still outside
    out = CLAMP.apply(target, previous, DT)
    assert out.targets[knee] == -0.24
    assert not out.position_clamped[knee] and not out.rate_clamped[knee]


def test_a_target_beyond_the_far_side_is_clamped_to_the_limit_then_rate_limited():
    knee = ROBOT.index("LF_knee")
    previous = np.clip(np.zeros(19), ROBOT.lower, ROBOT.upper)
    previous[knee] = -0.25
    target = previous.copy()
    target[knee] = 5.0
    out = CLAMP.apply(target, previous, DT)
    assert out.targets[knee] == -0.25 + 7.5 * DT
    assert out.position_clamped[knee] and out.rate_clamped[knee]
