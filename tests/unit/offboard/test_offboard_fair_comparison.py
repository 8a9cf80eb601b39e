"""Fair-comparison tools: stride matching, gait-cycle averaging, sway about a line, Pareto front."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.fair_comparison import (
    ComparisonPoint,
    cycle_samples,
    figure_name,
    gait_averaged,
    match_stride,
    moving_average,
    pareto_front,
    phase_table,
    plot_pareto,
    sway_about_line,
    walking_speed,
)


def completion_time(k: float, p: float = -1.0):
    """A completion time ~ k stride^p, with a record of the strides asked for."""
    asked = []

    def measure(stride: float) -> float:
        asked.append(stride)
        return k * stride**p

    return measure, asked


@settings(max_examples=100, deadline=None)
@given(st.floats(0.3, 3.0), st.floats(20.0, 200.0), st.floats(0.01, 0.08))
def test_a_reachable_completion_time_is_matched_within_5_percent(p, target, start):
    # k such that the target is reached at some stride inside [0.005, 0.08]
    stride_star = 0.04
    measure, _ = completion_time(target * stride_star**p, -p)
    m = match_stride(measure, target, 0.005, 0.08, start)
    assert m.matched
    assert abs(m.value - target) <= 0.05 * target
    assert abs(m.relative_error) <= 0.05


def test_matching_a_1_over_stride_law_takes_one_step_from_the_start():
    measure, asked = completion_time(3.0)
    m = match_stride(measure, 50.0, 0.005, 0.08, 0.04)
    assert asked == pytest.approx([0.04, 0.06])
    assert m.stride == pytest.approx(0.06)


def test_a_target_faster_than_the_largest_stride_is_reported_unmatched_at_that_stride():
    measure, asked = completion_time(3.0)  # 0.08 m gives 37.5 s
    m = match_stride(measure, 28.0, 0.005, 0.08, 0.06)
    assert not m.matched
    assert m.stride == pytest.approx(0.08)
    assert m.value == pytest.approx(37.5)
    assert asked.count(0.08) == 1


def test_a_speed_is_matched_with_a_rising_law():
    m = match_stride(lambda s: 1.2 * s, 0.05, 0.001, 0.08, 0.06, exponent=1.0)
    assert m.matched and m.stride == pytest.approx(0.05 / 1.2, rel=0.05)


def test_an_incomplete_run_counting_as_infinitely_slow_steers_to_longer_strides():
    def measure(stride: float) -> float:
        return math.inf if stride < 0.03 else 2.4 / stride

    m = match_stride(measure, 40.0, 0.005, 0.08, 0.01)
    assert m.matched and m.stride == pytest.approx(0.06, rel=0.05)


def test_the_search_stops_after_max_evals():
    calls = []
    match_stride(
        lambda s: calls.append(s) or 100.0 + 1e-3 * len(calls), 50.0, 0.01, 0.08, 0.02, max_evals=3
    )
    assert len(calls) <= 3


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"target": 0.0}, "target must be a finite number > 0"),
        ({"lo": 0.08, "hi": 0.01}, "stride range must satisfy 0 < lo < hi"),
        ({"max_evals": 0}, "max_evals must be >= 1"),
    ],
)
def test_bad_search_arguments_are_refused(kwargs, text):
    args = {"target": 40.0, "lo": 0.01, "hi": 0.08, "start": 0.04} | kwargs
    with pytest.raises(ValueError, match=text):
        match_stride(lambda s: 1.0 / s, **args)


def test_one_cycle_average_removes_the_gaits_sway_and_keeps_a_steady_offset():
    n = 200  # samples per gait cycle
    t = np.arange(20 * n)
    e = 0.004 + 0.03 * np.sin(2 * np.pi * t / n) + 0.01 * np.sin(4 * np.pi * t / n)
    f = gait_averaged(e, n)
    assert f.cycle_rms_m == pytest.approx(0.004, rel=1e-6)
    assert f.cycle_max_m == pytest.approx(0.004, rel=1e-6)
    assert f.rms_m == pytest.approx(math.sqrt(0.004**2 + 0.03**2 / 2 + 0.01**2 / 2), rel=1e-3)
    assert f.mean_m == pytest.approx(0.004, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=300), st.integers(1, 50))
def test_the_cycle_average_never_exceeds_the_raw_maximum(values, window):
    f = gait_averaged(np.array(values), window)
    assert f.cycle_max_m <= f.max_m + 1e-12
    assert f.cycle_rms_m <= f.max_m + 1e-12


def test_moving_average_has_one_value_per_full_window():
    np.testing.assert_allclose(moving_average(np.arange(6.0), 3), [1, 2, 3, 4])


def test_cycle_samples_is_the_gait_period_in_ticks():
    assert cycle_samples(1 / 0.7, 0.005) == 286
    with pytest.raises(ValueError, match="must be > 0 s"):
        cycle_samples(0.0, 0.005)


@settings(max_examples=50, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(0.001, 0.05), st.floats(0.02, 0.2))
def test_sway_about_the_line_is_the_rms_of_a_sinusoid_across_any_heading(heading, amp, speed):
    tick = 0.005
    t = np.arange(6000) * tick
    along, across = speed * t, amp * np.sin(2 * np.pi * 0.7 * t)
    c, s = math.cos(heading), math.sin(heading)
    xy = np.column_stack((1.0 + c * along - s * across, -2.0 + s * along + c * across))
    sway = sway_about_line(xy, tick)
    assert sway.rms_m == pytest.approx(amp / math.sqrt(2), rel=0.02)
    assert sway.speed_mps == pytest.approx(speed, rel=0.01)
    assert math.remainder(sway.heading_rad - heading, 2 * math.pi) == pytest.approx(0.0, abs=0.02)


def test_pareto_front_keeps_only_points_nothing_beats_in_time_and_error():
    pts = [(28.0, 0.024), (54.0, 0.021), (48.0, 0.021), (60.0, 0.030), (28.0, 0.025)]
    assert pareto_front(pts) == [0, 2]


def test_pareto_plot_writes_one_figure_per_path(tmp_path):
    pts = [
        ComparisonPoint("straight", "sac-ic", 28.1, 0.0245, 0.055),
        ComparisonPoint("straight", "pi", 54.1, 0.021, 0.037),
        ComparisonPoint(
            "offboard/validation/paths/val-04-corner.csv", "pi", 90.0, 0.05, 0.2, False
        ),
    ]
    files = plot_pareto(pts, tmp_path)
    assert [f.name for f in files] == ["pareto_straight.png", "pareto_val-04-corner.png"]
    assert all(f.stat().st_size > 1000 for f in files)


def test_figure_names_are_safe_file_names():
    assert figure_name("figure-8") == "pareto_figure-8.png"
    assert figure_name("a b/c d.csv") == "pareto_c-d.png"


def test_phase_table_averages_the_commands_of_each_gait_phase():
    period, freq, bins = 0.1, 0.5, 8  # 20 commands per gait cycle
    k = np.arange(200)
    phase = (k * period * freq) % 1.0
    cmds = np.column_stack((phase, 1.0 - phase, np.where(phase < 0.5, 0.1, -0.1)))
    table = phase_table(cmds, period, freq, bins=bins)
    lo = np.arange(bins) / bins
    assert np.all((lo - 1e-9 <= table[:, 0]) & (table[:, 0] < lo + 1 / bins))
    np.testing.assert_allclose(table[:, 0] + table[:, 1], 1.0)
    np.testing.assert_allclose(table[:, 2], [0.1] * 4 + [-0.1] * 4)


def test_phase_table_leaves_out_the_start_transient():
    cmds = np.zeros((100, 3))
    cmds[:40] = 1.0
    np.testing.assert_allclose(phase_table(cmds, 0.1, 0.5, bins=4, skip_s=4.0), 0.0)


def test_phase_table_refuses_a_run_too_short_to_fill_its_bins():
    with pytest.raises(ValueError, match=r"no command in gait-phase bin \d+ of 10"):
        phase_table(np.zeros((3, 3)), 0.1, 0.5, bins=10)


def test_the_walking_speed_ignores_the_sway_of_each_gait_cycle() -> None:
    tick, window = 0.005, 200  # one cycle: 1 s
    t = np.arange(4000) * tick
    xy = np.column_stack((0.1 * t, 0.02 * np.sin(2 * np.pi * t)))
    assert walking_speed(xy, tick, window) == pytest.approx(0.1, rel=1e-3)


def test_the_walking_speed_holds_on_a_curve() -> None:
    tick, r, v = 0.005, 0.5, 0.08
    a = np.arange(6000) * tick * v / r
    xy = np.column_stack((r * np.sin(a), r * (1 - np.cos(a))))
    assert walking_speed(xy, tick, 100) == pytest.approx(v, rel=1e-3)


def test_a_walking_speed_needs_more_than_one_gait_cycle() -> None:
    with pytest.raises(ValueError, match=r"more than one gait cycle of samples \(10\)"):
        walking_speed(np.zeros((10, 2)), 0.005, 10)
