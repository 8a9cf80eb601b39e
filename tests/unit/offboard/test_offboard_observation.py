"""Observation (eq. 2-5): flattened robot-frame window and SAC-IC's bounded integral sums."""

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from offboard.observation import OBSERVATION_VERSION, ObservationBuilder, ObservationConfig

WINDOW = np.array([[0.1, 0.02], [0.2, 0.03], [0.3, 0.05]])


def test_observation_is_the_flattened_scaled_window():
    ob = ObservationBuilder(ObservationConfig(position_scale=2.0), n_points=3)
    out = ob.build(WINDOW, 0)
    assert out.dtype == np.float32
    assert ob.size == 6
    np.testing.assert_allclose(out, 2.0 * np.array([0.1, 0.02, 0.2, 0.03, 0.3, 0.05]), rtol=1e-6)


def test_integral_compensation_sums_the_first_point_each_step():
    cfg = ObservationConfig(integral=True, position_scale=1.0, ic_scale=1.0)
    ob = ObservationBuilder(cfg, n_points=3)
    assert ob.size == 8
    for k in range(1, 4):
        out = ob.build(WINDOW, 0)
        np.testing.assert_allclose(out[6:], [0.1 * k, 0.02 * k], rtol=1e-6)
    np.testing.assert_allclose(ob.integral_sum, [0.3, 0.06])


def test_integral_sum_is_scaled_in_the_observation():
    ob = ObservationBuilder(ObservationConfig(integral=True, ic_scale=0.5), n_points=3)
    out = ob.build(WINDOW, 0)
    np.testing.assert_allclose(out[6:], [0.05, 0.01], rtol=1e-6)


def test_integral_sum_is_clipped_per_axis_against_windup():
    cfg = ObservationConfig(integral=True, ic_scale=1.0, ic_bound_x=0.25, ic_bound_y=0.05)
    ob = ObservationBuilder(cfg, n_points=3)
    for _ in range(10):
        out = ob.build(WINDOW, 0)
    np.testing.assert_allclose(out[6:], [0.25, 0.05], rtol=1e-6)
    # Unwinding starts at once from the bound, not from the unclipped sum.
    out = ob.build(-WINDOW, 0)
    np.testing.assert_allclose(out[6:], [0.15, 0.03], rtol=1e-6)


def test_integral_resets_when_the_window_jumps_more_than_the_limit():
    cfg = ObservationConfig(integral=True, ic_scale=1.0, ic_reset_advance=2)
    ob = ObservationBuilder(cfg, n_points=3)
    ob.build(WINDOW, 0)
    ob.build(WINDOW, 2)  # a normal advance keeps the sum
    np.testing.assert_allclose(ob.integral_sum, [0.2, 0.04])
    out = ob.build(WINDOW, 3)  # a jump clears it; this step's point is summed afresh
    np.testing.assert_allclose(out[6:], [0.1, 0.02], rtol=1e-6)


def test_integral_decays_when_configured_instead_of_reset():
    cfg = ObservationConfig(
        integral=True, ic_scale=1.0, ic_reset_advance=0, ic_reset_mode="decay", ic_decay=0.5
    )
    ob = ObservationBuilder(cfg, n_points=3)
    ob.build(WINDOW, 0)
    ob.build(WINDOW, 0)
    out = ob.build(WINDOW, 1)
    np.testing.assert_allclose(out[6:], [0.2 * 0.5 + 0.1, 0.04 * 0.5 + 0.02], rtol=1e-6)


def test_reset_clears_the_integral():
    ob = ObservationBuilder(ObservationConfig(integral=True), n_points=3)
    ob.build(WINDOW, 0)
    ob.reset()
    np.testing.assert_allclose(ob.integral_sum, [0.0, 0.0])


def test_window_of_the_wrong_shape_is_refused():
    ob = ObservationBuilder(n_points=5)
    with pytest.raises(ValueError, match=r"\(5, 2\)"):
        ob.build(WINDOW, 0)


def test_layout_names_every_entry_in_order():
    ob = ObservationBuilder(ObservationConfig(integral=True), n_points=3)
    names = [f.name for f in ob.layout()]
    assert names == ["x1", "y1", "x2", "y2", "x3", "y3", "sum_x1", "sum_y1"]
    assert [f.index for f in ob.layout()] == list(range(ob.size))
    assert {f.unit for f in ob.layout()} == {"m", "m·step"}


def test_docs_table_matches_the_version_and_defaults():
    doc = (Path(__file__).parents[3] / "docs" / "observation.md").read_text()
    assert re.search(rf"[Vv]ersion[^\n]*\b{OBSERVATION_VERSION}\b", doc)
    cfg = ObservationConfig()
    assert f"{cfg.position_scale:g}" in doc
    assert f"{cfg.ic_scale:g}" in doc
    for name in ("x1", "y1", "sum_x1", "sum_y1"):
        assert f"`{name}`" in doc


window_values = st.floats(-1e6, 1e6)


@given(
    windows=st.lists(
        st.tuples(st.lists(window_values, min_size=6, max_size=6), st.integers(0, 10)),
        min_size=1,
        max_size=30,
    ),
    bounds=st.tuples(st.floats(0.0, 100.0), st.floats(0.0, 100.0)),
)
def test_integral_sums_never_leave_their_bounds(windows, bounds):
    cfg = ObservationConfig(integral=True, ic_bound_x=bounds[0], ic_bound_y=bounds[1])
    ob = ObservationBuilder(cfg, n_points=3)
    for values, advanced in windows:
        out = ob.build(np.array(values).reshape(3, 2), advanced)
        assert np.all(np.isfinite(out))
        sx, sy = ob.integral_sum
        assert abs(sx) <= bounds[0]
        assert abs(sy) <= bounds[1]
