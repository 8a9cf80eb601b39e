"""The driver's fused per-write clamp equals check_finite then apply, on both of its paths."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.clamp import MAX_ABS_TARGET_RAD, JointClamp
from hal.errors import TargetError
from hal.robot import load_robot

ROBOT = load_robot("salamander")
N = len(ROBOT.joint_names)
CLAMPS = {
    kind: JointClamp(ROBOT.joint_names, ROBOT.lower, ROBOT.upper, ROBOT.max_speed, kernel=kind)
    for kind in ("numpy", "compiled")
}
vectors = st.lists(st.floats(-8.0, 8.0, allow_nan=False), min_size=N, max_size=N).map(np.array)
periods = st.sampled_from([0.005, 0.0025, 0.01, 1e-4])


@pytest.mark.parametrize("kind", sorted(CLAMPS))
@settings(max_examples=300, deadline=None)
@given(target=vectors, previous=vectors, dt=periods)
def test_limit_gives_the_targets_and_masks_of_apply_bit_for_bit(kind, target, previous, dt):
    clamp = CLAMPS[kind]
    want = clamp.apply(target, previous, dt)
    out = np.empty(N)
    changed = clamp.limit(target, previous, dt, out)
    assert np.array_equal(out, want.targets)
    assert changed == int(np.count_nonzero(want.position_clamped | want.rate_clamped))
    if changed:
        assert np.array_equal(clamp.position_clamped, want.position_clamped)
        assert np.array_equal(clamp.rate_clamped, want.rate_clamped)


@pytest.mark.parametrize("kind", sorted(CLAMPS))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 2 * MAX_ABS_TARGET_RAD])
def test_limit_refuses_a_bad_target_naming_the_joint(kind, bad):
    target = np.zeros(N)
    target[ROBOT.index("RH_knee")] = bad
    with pytest.raises(TargetError, match="RH_knee"):
        CLAMPS[kind].limit(target, np.zeros(N), 0.005, np.empty(N))


@pytest.mark.parametrize("kind", sorted(CLAMPS))
def test_limit_refuses_a_wrong_number_of_targets(kind):
    with pytest.raises(TargetError, match=f"expected {N} joint targets"):
        CLAMPS[kind].limit(np.zeros(N - 1), np.zeros(N), 0.005, np.empty(N))


def test_limit_takes_a_list_of_numbers_like_check_finite():
    out = np.empty(N)
    assert CLAMPS["numpy"].limit([0.0] * N, np.zeros(N), 0.005, out) == 0
    assert np.array_equal(out, np.zeros(N))


def test_an_unknown_clamp_kernel_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match="auto, compiled, numpy"):
        JointClamp(ROBOT.joint_names, ROBOT.lower, ROBOT.upper, ROBOT.max_speed, kernel="fast")
