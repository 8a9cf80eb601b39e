"""Observation version 3: the integral of the trunk's cross-track error, zero on any followed path."""

import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.config import HighLevelConfig
from offboard.controllers.onnx_policy import (
    PolicyMismatchError,
    SacIcPaperPolicy,
    check_metadata,
    interface_metadata,
    policy_path,
    read_metadata,
)
from offboard.geometry import Pose2D
from offboard.observation import (
    ObservationBuilder,
    ObservationConfig,
    mirror_indices,
    observation_size,
)
from offboard.path_generator import integrate_curvature
from offboard.paths import Path2D, make_path, resample
from offboard.simulated_config import load_simulated_config
from offboard.tracker import PathTracker
from typedconfig import ConfigError
from wire.command import CommandLimits

V3 = ObservationConfig(integral=True, version=3)
WINDOW = np.array([[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]])


def arc_path(radius: float, sign: float, length: float = 3.0) -> Path2D:
    pts = integrate_curvature(np.full(round(length / 0.005), sign / radius), 0.005)
    return Path2D(resample(pts, 0.1), "arc", start_yaw=0.0)


def s_path(radius: float) -> Path2D:
    n = round(0.5 * math.pi * radius / 0.005)
    kappa = np.concatenate((np.full(n, 1 / radius), np.full(n, -1 / radius), np.zeros(200)))
    return Path2D(resample(integrate_curvature(kappa, 0.005), 0.1), "s", start_yaw=0.0)


def follow_exactly(path: Path2D, cfg: HighLevelConfig, step_m: float, phase: float) -> np.ndarray:
    """The tracker's integral entries over a walk along the path polyline itself."""
    tracker = PathTracker(path, cfg)
    sums = []
    s = phase
    while s < path.length - 0.05:
        x, y = path.point_xy(s)
        seg = path.project((x, y)).segment
        step = tracker.step(Pose2D(x, y, path.segment_heading(seg)))
        sums.append(step.observation[2 * cfg.window.n :] / cfg.observation.ic_scale)
        s += step_m
    return np.array(sums)


paths = st.one_of(
    st.just(make_path("straight")),
    st.builds(arc_path, st.floats(0.4, 3.0), st.sampled_from((-1.0, 1.0))),
    st.builds(s_path, st.floats(0.4, 2.0)),
    st.just(make_path("sine")),
)


@settings(max_examples=30, deadline=None)
@given(paths, st.floats(0.004, 0.02), st.floats(0.0, 0.1))
def test_version_3_integral_stays_zero_on_straight_arc_and_s_paths_followed_exactly(
    path, step_m, phase
):
    cfg = HighLevelConfig(observation=V3)
    sums = follow_exactly(path, cfg, step_m, phase)
    assert sums.shape[1] == 1
    np.testing.assert_allclose(sums, 0.0, atol=1e-9)


def follow_beside(path: Path2D, cfg: HighLevelConfig, offset: float) -> np.ndarray:
    tracker = PathTracker(path, cfg)
    sums = []
    for s in np.arange(0.0, path.length - 0.05, 0.01):
        x, y = path.point_xy(s)
        seg = path.project((x, y)).segment
        h = path.segment_heading(seg)
        pose = Pose2D(x - math.sin(h) * offset, y + math.cos(h) * offset, h)
        sums.append(tracker.step(pose).observation[-1] / cfg.observation.ic_scale)
    return np.array(sums)


def test_version_3_integral_of_a_robot_walking_beside_an_arc_winds_to_the_bound_away_from_it():
    cfg = HighLevelConfig(observation=V3)
    sums = follow_beside(arc_path(0.8, 1.0), cfg, 0.02)  # 2 cm left of the path
    assert sums[0] == pytest.approx(-0.02, abs=1e-9)
    assert sums[-1] == pytest.approx(-cfg.observation.ic_bound_e)


def test_version_2_sum_sits_at_its_clip_on_an_arc_followed_exactly():
    cfg = HighLevelConfig(observation=ObservationConfig(integral=True, version=2))
    sums = follow_exactly(arc_path(0.4, 1.0), cfg, 0.01, 0.0)
    assert sums[-1, 1] == pytest.approx(cfg.observation.ic_bound_y)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.integers(0, 10)),
        min_size=1,
        max_size=60,
    ),
    st.floats(0.0, 10.0),
    st.floats(0.0, 10.0),
)
def test_version_3_integral_never_leaves_its_bound_whatever_the_errors(errors, bound, band):
    ob = ObservationBuilder(
        ObservationConfig(integral=True, version=3, ic_bound_e=bound, ic_band_m=band), 3
    )
    for e, advanced in errors:
        out = ob.build(WINDOW, advanced, e)
        assert np.all(np.isfinite(out))
        assert abs(ob.integral_sum[0]) <= bound


def test_a_steady_offset_grows_the_sum_by_minus_the_error_per_step_until_the_bound():
    ob = ObservationBuilder(ObservationConfig(integral=True, version=3, ic_bound_e=0.05), 3)
    got = [ob.build(WINDOW, 0, 0.02)[-1] / ob.cfg.ic_scale for _ in range(4)]
    np.testing.assert_allclose(got, [-0.02, -0.04, -0.05, -0.05], rtol=1e-6)


def test_errors_outside_the_band_leave_the_sum_unchanged():
    ob = ObservationBuilder(ObservationConfig(integral=True, version=3, ic_band_m=0.1), 3)
    ob.build(WINDOW, 0, -0.05)
    ob.build(WINDOW, 0, 0.3)
    ob.build(WINDOW, 0, -0.25)
    np.testing.assert_allclose(ob.integral_sum, [0.05])


def test_a_window_jump_resets_the_version_3_sum():
    ob = ObservationBuilder(ObservationConfig(integral=True, version=3, ic_reset_advance=3), 3)
    ob.build(WINDOW, 0, 0.05)
    ob.build(WINDOW, 4, 0.01)
    np.testing.assert_allclose(ob.integral_sum, [-0.01])


def test_version_3_with_integral_refuses_a_build_without_the_cross_track_error():
    with pytest.raises(ValueError, match="needs the trunk's cross-track error: pass cross_track"):
        ObservationBuilder(V3, 3).build(WINDOW, 0)


def test_version_3_layout_has_one_integral_entry_after_the_window():
    ob = ObservationBuilder(V3, 3)
    assert [f.name for f in ob.layout()] == ["x1", "y1", "x2", "y2", "x3", "y3", "sum_ey"]
    assert ob.size == observation_size(V3, 3) == 7
    assert observation_size(ObservationConfig(integral=False, version=3), 3) == 6


def test_mirroring_negates_the_lateral_integral_of_either_version():
    assert mirror_indices(V3, 3) == [1, 3, 5, 6]
    assert mirror_indices(ObservationConfig(integral=True, version=2), 3) == [1, 3, 5, 7]


def test_a_bad_version_is_a_config_error_naming_the_key(tmp_path):
    f = tmp_path / "planner.yaml"
    f.write_text("highlevel:\n  observation: {integral: true, version: 4}\n")
    with pytest.raises(ConfigError, match=r"observation\.version.*4"):
        load_simulated_config(f)


def v3_planner():
    cfg = load_simulated_config()
    hl = cfg.highlevel
    from dataclasses import replace

    return replace(cfg, highlevel=replace(hl, observation=replace(hl.observation, version=3)))


def test_policy_metadata_says_the_configs_version_and_its_integral_settings():
    meta = interface_metadata(v3_planner(), True)
    assert meta["observation_version"] == "3"
    assert set(json.loads(meta["integral_settings"])) == {
        "ic_scale",
        "ic_reset_advance",
        "ic_reset_mode",
        "ic_decay",
        "ic_bound_e",
        "ic_band_m",
    }


def test_version_2_policy_metadata_keeps_its_integral_settings():
    meta = interface_metadata(load_simulated_config(), True)
    assert meta["observation_version"] == "2"
    assert (
        meta["integral_settings"] == read_metadata(policy_path("sac-ic-paper"))["integral_settings"]
    )


def test_the_shipped_version_2_policy_loads_under_a_version_3_config_and_gets_version_2():
    policy = SacIcPaperPolicy(v3_planner(), CommandLimits())
    assert policy.observation_version == 2
    tracker = PathTracker.for_controller(make_path("straight"), v3_planner().highlevel, policy)
    assert tracker.observation.cfg.version == 2
    assert tracker.observation.size == 12


def test_a_policy_of_an_unknown_observation_version_is_refused_naming_the_key():
    meta = read_metadata(policy_path("sac-ic-paper"))
    meta["observation_version"] = "7"
    with pytest.raises(
        PolicyMismatchError,
        match=re.escape("observation_version: policy was trained on observation version 7"),
    ):
        check_metadata(meta, load_simulated_config(), CommandLimits(), "x.onnx")


def test_the_shipped_version_2_policy_walks_the_same_under_a_version_3_config():
    from offboard.evaluation import run_episode
    from simulation.lockstep import LockstepRobot

    runs = []
    for cfg in (load_simulated_config(), v3_planner()):
        with LockstepRobot("salamander") as sim:
            policy = SacIcPaperPolicy(cfg, sim.controller.limits)
            runs.append(run_episode(sim, make_path("straight"), policy, cfg, seconds_max=3.0).xy)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_docs_describe_version_3_with_its_entry_and_defaults():
    from pathlib import Path

    doc = (Path(__file__).parents[3] / "docs" / "observation.md").read_text()
    cfg = ObservationConfig()
    assert "`sum_ey` (version 3)" in doc
    for key, value in (("ic_bound_e", cfg.ic_bound_e), ("ic_band_m", cfg.ic_band_m)):
        assert re.search(rf"\| `{key}` \| {value:g} \|", doc)
    assert re.search(rf"\| `version` \| {cfg.version} \| 2, 3 \|", doc)
