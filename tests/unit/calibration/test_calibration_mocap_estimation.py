"""Mocap body-to-trunk offset from a synthetic straight walk and reference, and the guard rails."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.errors import CalibrationRefusedError
from calibration.procedures.mocap_offset import DEFAULT_REFERENCE_POINT, estimate_mocap_offset
from hal.rotations import quat_from_yaw, quat_mul, quat_to_matrix

PERIOD = 1.0 / 0.7
BODY_T = np.array([0.03, -0.02, 0.015])
BODY_YAW = math.radians(5.0)


def _body(p_trunk, yaw_trunk):
    q_t = quat_from_yaw(yaw_trunk)
    return p_trunk + quat_to_matrix(q_t) @ BODY_T, quat_mul(q_t, quat_from_yaw(BODY_YAW))


def _walk(seconds=15.0, turn_rate=0.0, speed=0.06):
    t = np.arange(0.0, seconds, 0.01)
    # Spine sway: the trunk yaws +-3 deg at the gait frequency about its direction of travel.
    heading = turn_rate * t
    sway = math.radians(3.0) * np.sin(2 * math.pi * t / PERIOD)
    xy = np.cumsum(speed * 0.01 * np.c_[np.cos(heading), np.sin(heading)], axis=0)
    poses = [
        _body(np.array([x, y, 0.12]), h + s) for (x, y), h, s in zip(xy, heading, sway, strict=True)
    ]
    return t, np.array([p for p, _ in poses]), np.array([q for _, q in poses])


def _reference(n=20, wobble=0.0):
    rng = np.random.default_rng(1)
    ps, qs, ms = [], [], []
    for _ in range(n):
        p_t = np.array([0.0, 0.0, 0.12])
        p, q = _body(p_t, 0.3)
        ps.append(p)
        qs.append(q)
        ms.append(
            p_t
            + quat_to_matrix(quat_from_yaw(0.3)) @ np.array(DEFAULT_REFERENCE_POINT)
            + rng.normal(0.0, wobble, 3)
        )
    return np.array(ps), np.array(qs), np.array(ms)


def _expected():
    c, s = math.cos(BODY_YAW), math.sin(BODY_YAW)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return -(rz.T @ BODY_T), -BODY_YAW


def test_yaw_and_translation_are_recovered_from_a_straight_walk_and_reference():
    res = estimate_mocap_offset(*_walk(), *_reference(), gait_period_s=PERIOD)
    u, yaw = _expected()
    assert np.allclose(res.translation, u, atol=1e-6)
    assert res.yaw_rad == pytest.approx(yaw, abs=math.radians(0.05))


def test_a_curved_walk_is_refused():
    with pytest.raises(CalibrationRefusedError, match="not straight"):
        estimate_mocap_offset(*_walk(turn_rate=0.05), *_reference(), gait_period_s=PERIOD)


def test_a_walk_that_is_too_short_is_refused():
    with pytest.raises(CalibrationRefusedError, match="too short"):
        estimate_mocap_offset(*_walk(seconds=6.0), *_reference(), gait_period_s=PERIOD)


def test_a_robot_that_did_not_walk_far_is_refused():
    with pytest.raises(CalibrationRefusedError, match="covered"):
        estimate_mocap_offset(*_walk(speed=0.01), *_reference(), gait_period_s=PERIOD)


def test_a_reference_marker_that_moved_is_refused():
    with pytest.raises(CalibrationRefusedError, match="reference measurement moved"):
        estimate_mocap_offset(*_walk(), *_reference(wobble=0.01), gait_period_s=PERIOD)


def test_too_few_reference_samples_are_refused():
    with pytest.raises(CalibrationRefusedError, match="matching samples"):
        estimate_mocap_offset(*_walk(), *_reference(n=3), gait_period_s=PERIOD)
