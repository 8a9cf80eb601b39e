"""Fair-comparison runs on the lockstep MuJoCo robot: stride budget, speed matching, sway floor."""

import pytest

from offboard.evaluation import evaluate
from offboard.fair_comparison import sway_about_line
from offboard.fair_runs import (
    base_stride,
    cycle_figures,
    gait_floor,
    open_loop_walk,
    speed_matched,
    sway_floor,
    with_base_stride,
)
from offboard.simulated_config import load_simulated_config


def test_the_stride_budget_of_pi_and_pure_pursuit_is_their_base_stride():
    cfg = load_simulated_config()
    for name in ("pi", "pure-pursuit"):
        assert base_stride(with_base_stride(cfg, name, 0.07), name) == 0.07
    with pytest.raises(ValueError, match="'sac-ic' has no stride budget; use one of"):
        with_base_stride(cfg, "sac-ic", 0.07)


def test_a_longer_open_loop_stride_walks_faster_along_a_straight_line():
    slow = sway_about_line(*open_loop_walk(0.04, 6.0))
    fast = sway_about_line(*open_loop_walk(0.08, 6.0))
    assert 0.0 < slow.speed_mps < fast.speed_mps
    assert 0.0 < fast.rms_m < 0.05


@pytest.mark.slow
def test_pi_is_run_at_the_stride_that_matches_a_reachable_completion_time():
    cfg = load_simulated_config()
    target = 1.1 * evaluate("straight", "pi", with_base_stride(cfg, "pi", 0.07)).metrics.duration_s
    run = speed_matched("pi", "straight", target, cfg, max_evals=5)
    assert run.match.matched
    assert abs(run.result.metrics.duration_s - target) <= 0.05 * target
    assert run.result.metrics.duration_s == run.match.value


@pytest.mark.slow
def test_the_sway_floor_walks_at_the_matched_speed_and_its_cycle_average_is_smaller():
    floor = sway_floor(0.06, seconds=10.0, max_evals=4)
    assert floor.match.matched
    assert 0.0 < floor.cycle_rms_m < floor.rms_m


def test_cycle_figures_of_an_eval_keep_the_raw_rms_of_its_metrics():
    res = evaluate("straight", "pure-pursuit", load_simulated_config(), seconds_max=12.0)
    f = cycle_figures(res)
    assert f.rms_m == pytest.approx(res.metrics.rms_cross_track_m, rel=1e-9)
    assert f.cycle_rms_m < f.rms_m


def test_the_eval_summary_gives_the_cycle_averaged_rms_beside_the_raw_one():
    res = evaluate("straight", "pi", load_simulated_config(), seconds_max=12.0)
    out = res.summary()
    assert out["cycle_rms_cross_track_m"] == pytest.approx(cycle_figures(res).cycle_rms_m)
    assert out["cycle_rms_cross_track_m"] < out["rms_cross_track_m"]


@pytest.mark.slow
def test_a_policys_gait_replayed_open_loop_walks_at_its_speed_along_a_line():
    # The paper's SAC-IC: its mean gait is left-right balanced, so its replay walks a line.
    cfg = load_simulated_config()
    res = evaluate("straight", "sac-ic-paper", cfg)
    own = sway_about_line(res.xy[800:], 0.005)
    floor = gait_floor(res, cfg.loop.control_period_s, seconds=20.0)
    # the per-phase mean of the commands loses their cycle-to-cycle variation: within 8 %
    assert floor.speed_mps == pytest.approx(own.speed_mps, rel=0.08)
    assert abs(floor.heading_drift_rad) < 0.05
    assert 0.0 < floor.rms_m <= res.metrics.rms_cross_track_m
