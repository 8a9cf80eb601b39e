"""Turning table: circle fit, curvature model, eq. 13's spine offset, and the guard rails."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calibration.errors import CalibrationRefusedError
from calibration.procedures.turning import (
    fit_circle,
    fit_turning_model,
    measure_turn,
    predict_radius,
    spine_for_radius,
)
from hal.calibration import TurnRow


@settings(max_examples=50, deadline=None)
@given(
    radius=st.floats(0.3, 20.0),
    cx=st.floats(-5.0, 5.0),
    cy=st.floats(-5.0, 5.0),
    start=st.floats(-math.pi, math.pi),
    sweep=st.floats(0.5, 6.0),
)
def test_circle_fit_recovers_the_radius_of_an_arc(radius, cx, cy, start, sweep):
    a = np.linspace(start, start + sweep, 200)
    xy = np.c_[cx + radius * np.cos(a), cy + radius * np.sin(a)]
    centre, r, rms = fit_circle(xy)
    assert r == pytest.approx(radius, rel=1e-6)
    assert np.allclose(centre, [cx, cy], atol=1e-6 * max(1.0, radius))
    assert rms < 1e-6


def _row(left, right, spine, k=None):
    if k is None:
        k = -10.0 * (left - right) - 1.0 * spine
    return TurnRow(
        left_m=left,
        right_m=right,
        spine_rad=spine,
        curvature_per_m=k,
        radius_m=1.0 / abs(k) if k else 1e9,
    )


ROWS = [
    _row(0.08, 0.03, 0.0),
    _row(0.07, 0.05, 0.0),
    _row(0.06, 0.06, 0.15),
    _row(0.06, 0.06, 0.25),
    _row(0.05, 0.07, 0.0),
]


def test_the_model_fits_a_linear_table_exactly():
    m = fit_turning_model(ROWS)
    assert m.per_stride_difference == pytest.approx(-10.0)
    assert m.per_spine == pytest.approx(-1.0)
    assert predict_radius(m, 0.08, 0.04, 0.1) == pytest.approx(1.0 / 0.5)


def test_spine_for_radius_inverts_the_model():
    m = fit_turning_model(ROWS)
    phi = spine_for_radius(m, -5.0)
    assert phi == pytest.approx(0.2)
    with pytest.raises(ValueError, match="beyond the limit"):
        spine_for_radius(m, -0.5)


def test_measure_turn_reads_a_left_circle_with_sway():
    t = np.arange(0.0, 30.0, 0.02)
    a = 0.05 * t  # yaw rate 0.05 rad/s at radius 1.2 m
    sway = 0.02 * np.sin(2 * math.pi * 0.7 * t)
    r = 1.2 + sway
    xy = np.c_[r * np.sin(a), 1.2 - r * np.cos(a)]
    row = measure_turn(t, xy, a, 0.04, 0.08, 0.0, gait_period_s=1 / 0.7)
    assert row.curvature_per_m > 0
    assert row.radius_m == pytest.approx(1.2, rel=0.02)


def test_too_few_rows_are_refused():
    with pytest.raises(CalibrationRefusedError, match="at least 4"):
        fit_turning_model(ROWS[:3])


def test_a_table_without_two_spine_offsets_is_refused():
    rows = [
        _row(0.08, 0.03, 0.0),
        _row(0.07, 0.05, 0.0),
        _row(0.05, 0.07, 0.0),
        _row(0.03, 0.08, 0.0),
    ]
    with pytest.raises(CalibrationRefusedError, match="same spine offset"):
        fit_turning_model(rows)


def test_a_non_monotonic_table_is_refused():
    rows = [*ROWS, _row(0.06, 0.06, 0.2, k=+0.3)]
    with pytest.raises(CalibrationRefusedError, match="not monotonic"):
        fit_turning_model(rows)


def test_a_model_that_misses_a_radius_is_refused():
    rows = [*ROWS[:4], _row(0.05, 0.07, 0.0, k=0.6)]
    with pytest.raises(CalibrationRefusedError, match="misses the measured radius"):
        fit_turning_model(rows)
