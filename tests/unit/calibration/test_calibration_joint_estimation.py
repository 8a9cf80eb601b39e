"""Joint offsets and directions from synthetic measurements, and the guard rails."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.errors import CalibrationRefusedError
from calibration.procedures.joint_offsets import (
    JointMeasurement,
    apply_calibration,
    estimate_joints,
    step_directions,
)

NAMES = ("a", "b", "c")
REF = np.array([0.0, 0.5, 1.0])


def _measure(offset, direction, seen_scale=1.0, noise=0.0, samples=10, step=0.1):
    offset, direction = np.asarray(offset, float), np.asarray(direction, float)
    rng = np.random.default_rng(0)
    readings = direction * REF + offset + rng.normal(0.0, noise, (samples, 3))
    cmd = np.full(3, step)
    # A servo step of +step reads +step; the joint really moves direction * step.
    return JointMeasurement(NAMES, REF, readings, cmd, cmd.copy(), seen_scale * direction * cmd)


def test_offsets_and_directions_are_recovered():
    res = estimate_joints(_measure([0.05, -0.1, 0.02], [1, -1, 1], noise=0.001))
    assert [res.joints[n].direction for n in NAMES] == [1, -1, 1]
    got = np.array([res.joints[n].offset_rad for n in NAMES])
    assert np.allclose(got, [0.05, -0.1, 0.02], atol=math.radians(0.1))


def test_applying_the_calibration_gives_the_true_angles():
    m = _measure([0.05, -0.1, 0.02], [1, -1, -1])
    res = estimate_joints(m)
    assert np.allclose(apply_calibration(NAMES, res.joints, m.readings[0]), REF)


def test_an_offset_beyond_the_bound_is_refused():
    with pytest.raises(CalibrationRefusedError, match=r"joint b: zero offset .* exceeds"):
        estimate_joints(_measure([0.0, 0.5, 0.0], [1, 1, 1]))


def test_an_observed_step_that_does_not_match_the_reading_is_inconsistent():
    with pytest.raises(CalibrationRefusedError, match="direction fit inconsistent"):
        estimate_joints(_measure([0.0, 0.0, 0.0], [1, 1, 1], seen_scale=0.4))


def test_a_joint_that_does_not_follow_the_command_is_refused():
    m = _measure([0.0, 0.0, 0.0], [1, 1, 1])
    m = JointMeasurement(
        NAMES, REF, m.readings, m.commanded_step, np.array([0.1, 0.0, 0.1]), m.observed_step
    )
    with pytest.raises(CalibrationRefusedError, match="joint b: commanded"):
        estimate_joints(m)


def test_readings_that_move_at_the_reference_are_refused():
    with pytest.raises(CalibrationRefusedError, match="hold it in the jig"):
        estimate_joints(_measure([0.0, 0.0, 0.0], [1, 1, 1], noise=0.05))


def test_too_few_samples_are_refused():
    with pytest.raises(CalibrationRefusedError, match="at least 5"):
        estimate_joints(_measure([0.0, 0.0, 0.0], [1, 1, 1], samples=2))


def test_direction_steps_point_towards_the_middle_of_the_range():
    steps = step_directions(np.array([-0.5, 0.5, 0.1]), np.full(3, -1.0), np.full(3, 1.0), 0.2)
    assert steps.tolist() == [0.2, -0.2, -0.2]
