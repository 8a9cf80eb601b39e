"""The clamp's input check admits exactly the finite targets within ±MAX_ABS_TARGET_RAD."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.clamp import MAX_ABS_TARGET_RAD, JointClamp
from hal.errors import TargetError

N = 5
CLAMP = JointClamp(tuple(f"j{i}" for i in range(N)), -np.ones(N), np.ones(N), np.ones(N))
values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-2 * MAX_ABS_TARGET_RAD, 2 * MAX_ABS_TARGET_RAD),
    st.sampled_from([MAX_ABS_TARGET_RAD, -MAX_ABS_TARGET_RAD, 1e300, -1e300]),
)


@given(st.lists(values, min_size=N, max_size=N))
def test_check_finite_admits_exactly_finite_targets_within_the_absurd_bound(v: list) -> None:
    arr = np.array(v)
    ok = bool(np.all(np.isfinite(arr)) and np.all(np.abs(arr) <= MAX_ABS_TARGET_RAD))
    if ok:
        assert np.array_equal(CLAMP.check_finite(arr), arr)
    else:
        with pytest.raises(TargetError, match="nothing sent"):
            CLAMP.check_finite(arr)


def test_targets_whose_squares_overflow_are_refused_naming_the_joint() -> None:
    arr = np.zeros(N)
    arr[3] = 1e200  # its square is inf
    with pytest.raises(TargetError, match="j3"):
        CLAMP.check_finite(arr)
