"""Generated paths: curvature bound, families, seeding, curriculum and the committed validation set."""

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.path_generator import (
    FAMILIES,
    VALIDATION_FAMILIES,
    VALIDATION_STARTS_M,
    PathGeneratorConfig,
    curvature_limit,
    generate,
    integrate_curvature,
    plot_validation_set,
    read_manifest,
    sample_path,
    validation_scenarios,
    validation_set,
    write_validation_set,
)
from offboard.paths import make_path, read_waypoints
from typedconfig import ConfigError

VALIDATION_DIR = Path(__file__).resolve().parents[3] / "offboard" / "validation"


def menger_curvature(points: np.ndarray) -> np.ndarray:
    """Curvature of the circle through each three consecutive points."""
    a, b, c = points[:-2], points[1:-1], points[2:]
    ab, bc, ca = b - a, c - b, a - c
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    la, lb, lc = (np.hypot(*v.T) for v in (ab, bc, ca))
    return 2.0 * np.abs(cross) / (la * lb * lc)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(FAMILIES), st.integers(0, 2**32 - 1))
def test_every_family_stays_within_the_curvature_bound(family, seed):
    cfg = PathGeneratorConfig()
    gen = generate(family, np.random.default_rng(seed), cfg)
    assert gen.max_curvature <= 1.0 / cfg.min_radius_m + 1e-12
    assert np.all(menger_curvature(gen.points) <= 1.0 / cfg.min_radius_m * 1.001)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(FAMILIES), st.integers(0, 2**32 - 1))
def test_every_path_starts_at_the_origin_heading_plus_x_with_its_drawn_length(family, seed):
    cfg = PathGeneratorConfig()
    pts = generate(family, np.random.default_rng(seed), cfg).points
    np.testing.assert_allclose(pts[0], (0.0, 0.0))
    assert abs(math.atan2(*(pts[1] - pts[0])[::-1])) < 1.0 / cfg.min_radius_m * 0.01
    length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    assert cfg.length_m[0] - 0.01 <= length <= cfg.length_m[1] + 0.01


def test_a_constant_curvature_integrates_to_points_on_the_circle():
    r = 0.4
    pts = integrate_curvature(np.full(400, 1.0 / r), 0.005)
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1] - r), r, atol=1e-12)


def test_straight_family_is_a_straight_line():
    pts = generate("straight", np.random.default_rng(3)).points
    np.testing.assert_allclose(pts[:, 1], 0.0, atol=1e-12)


def test_a_corner_turns_between_30_and_120_degrees_and_ends_straight():
    for seed in range(20):
        pts = generate("corner", np.random.default_rng(seed)).points
        d0, d1 = pts[1] - pts[0], pts[-1] - pts[-2]
        turn = abs(math.atan2(d0[0] * d1[1] - d0[1] * d1[0], d0 @ d1))
        assert math.radians(29.9) <= turn <= math.radians(120.1)


def test_the_same_seed_gives_the_same_training_path_and_another_seed_another():
    cfg = PathGeneratorConfig()
    a = sample_path(np.random.default_rng(5), cfg, 0.1)
    b = sample_path(np.random.default_rng(5), cfg, 0.1)
    c = sample_path(np.random.default_rng(6), cfg, 0.1)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.points.shape != c.points.shape or not np.allclose(a.points, c.points)


def test_training_path_is_resampled_to_the_spacing_and_starts_along_its_first_segment():
    p = sample_path(np.random.default_rng(1), PathGeneratorConfig(), 0.1)
    np.testing.assert_allclose(np.hypot(*np.diff(p.points, axis=0).T), p.spacing, rtol=0.02)
    d = p.points[1] - p.points[0]
    assert abs(math.remainder(p.start_pose.yaw - math.atan2(d[1], d[0]), 2 * math.pi)) < 0.15


def test_training_draws_each_family_in_proportion_to_its_weight():
    cfg = PathGeneratorConfig(families=["straight", "arc"], weights=[3.0, 1.0])
    rng = np.random.default_rng(0)
    names = [sample_path(rng, cfg, 0.1).name for _ in range(400)]
    assert 0.68 <= names.count("straight") / len(names) <= 0.82


def test_curriculum_grows_the_curvature_bound_from_the_start_radius_to_the_minimum_radius():
    cfg = PathGeneratorConfig(curriculum_episodes=100, curriculum_start_radius_m=2.0)
    assert curvature_limit(cfg, 0) == pytest.approx(0.5)
    assert curvature_limit(cfg, 50) == pytest.approx(0.5 + 0.5 * (2.5 - 0.5))
    assert curvature_limit(cfg, 100) == pytest.approx(2.5)
    assert curvature_limit(cfg, 10_000) == pytest.approx(2.5)


def test_without_curriculum_the_bound_is_the_minimum_radius_from_the_first_episode():
    assert curvature_limit(PathGeneratorConfig(), 0) == pytest.approx(2.5)


def test_early_curriculum_paths_are_gentle():
    cfg = PathGeneratorConfig(curriculum_episodes=1000, curriculum_start_radius_m=2.0)
    rng = np.random.default_rng(2)
    for family in FAMILIES:
        assert generate(family, rng, cfg, curvature_limit(cfg, 0)).max_curvature <= 0.5 + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "key", "text"),
    [
        ({"families": ["zigzag"]}, "families", "unknown ['zigzag']"),
        ({"families": ["arc"], "weights": [1.0, 2.0]}, "weights", "2 weights for 1 families"),
        ({"weights": [0.0] * 6}, "weights", "at least one weight must be > 0"),
        ({"length_m": [3.0, 2.0]}, "length_m", "low <= high"),
        ({"min_radius_m": 1.0, "max_radius_m": 0.5}, "max_radius_m", "below min_radius_m"),
    ],
)
def test_a_bad_generator_config_is_refused_naming_the_key(kwargs, key, text):
    with pytest.raises(ConfigError, match=re.escape(text)) as err:
        PathGeneratorConfig(**kwargs)
    assert err.value.key == key


def test_validation_set_covers_each_family_starting_on_the_path():
    vs = validation_set()
    assert [v.family for v in vs[::2]] == list(VALIDATION_FAMILIES)
    assert {v.start_offset_m for v in vs} == set(VALIDATION_STARTS_M)
    assert all(v.start_yaw_rad == 0.0 for v in vs)


def test_validation_set_is_not_drawn_by_any_training_env_seed():
    cfg = PathGeneratorConfig()
    val = [v.path.points for v in validation_set(cfg)]
    for env_seed in range(0, 1000, 7):
        gen = generate("arc", np.random.default_rng(env_seed), cfg).points
        assert all(g.shape != gen.shape or not np.allclose(g, gen) for g in val)


def test_committed_validation_csvs_are_the_generators_output(tmp_path):
    write_validation_set(tmp_path)
    committed = read_manifest(VALIDATION_DIR)
    assert committed == read_manifest(tmp_path)
    for row in committed:
        np.testing.assert_allclose(
            read_waypoints(VALIDATION_DIR / row["file"]),
            read_waypoints(tmp_path / row["file"]),
            atol=2e-6,
        )


def test_validation_csvs_load_as_planner_paths():
    for row in read_manifest(VALIDATION_DIR):
        path = make_path(str(VALIDATION_DIR / row["file"]))
        assert path.length == pytest.approx(float(row["length_m"]), abs=0.01)


def test_a_missing_manifest_is_an_error_naming_the_file(tmp_path):
    with pytest.raises(ConfigError, match=r"manifest\.csv: validation manifest not found"):
        read_manifest(tmp_path)


def test_validation_scenarios_give_each_committed_file_with_its_start():
    scenarios = validation_scenarios()
    assert len(scenarios) == len(validation_set())
    assert all(Path(s.path_file).is_file() for s in scenarios)
    assert {s.start_offset_m for s in scenarios} == set(VALIDATION_STARTS_M)


def test_a_manifest_naming_a_missing_file_is_an_error_naming_its_line(tmp_path):
    write_validation_set(tmp_path)
    (tmp_path / "paths" / "val-01-arc.csv").unlink()
    with pytest.raises(
        ConfigError, match=r"manifest\.csv: line 3: paths/val-01-arc\.csv not found"
    ):
        validation_scenarios(tmp_path)


def test_the_validation_overview_figure_is_written(tmp_path):
    plot_validation_set(VALIDATION_DIR, tmp_path / "v.png")
    assert (tmp_path / "v.png").stat().st_size > 5000
