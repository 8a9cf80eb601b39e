"""Named paths, CSV waypoint files, resampling and cross-track of the discretized paths."""

import math

import numpy as np
import pytest

from offboard.paths import PATH_NAMES, Path2D, PathConfig, make_path, resample
from typedconfig import ConfigError


@pytest.mark.parametrize("name", PATH_NAMES)
def test_named_paths_start_at_origin_heading_plus_x(name):
    path = make_path(name)
    assert path.start_pose.x == 0.0
    assert path.start_pose.y == 0.0
    assert path.start_pose.yaw == 0.0
    np.testing.assert_allclose(path.points[0], [0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("name", PATH_NAMES)
@pytest.mark.parametrize("spacing", [0.05, 0.1, 0.2])
def test_named_paths_are_evenly_spaced(name, spacing):
    path = make_path(name, spacing)
    steps = np.hypot(*np.diff(path.points, axis=0).T)
    # Arc-length spacing; chords on curves are a hair shorter.
    assert np.all(np.abs(steps - path.spacing) < 0.01 * spacing)
    assert abs(path.spacing - spacing) <= spacing / 2


@pytest.mark.parametrize(
    ("name", "length"),
    [
        ("straight", 3.0),
        ("circle", 2 * math.pi * 1.0),
        ("figure-8", 2 * 2 * math.pi * 0.8),
    ],
)
def test_named_path_lengths_match_their_defaults(name, length):
    assert make_path(name).length == pytest.approx(length, rel=2e-3)


def test_straight_runs_along_plus_x():
    path = make_path("straight")
    np.testing.assert_allclose(path.points[:, 1], 0.0)
    np.testing.assert_allclose(path.points[-1], [3.0, 0.0])


def test_sine_has_configured_amplitude_and_ends_on_the_axis():
    path = make_path("sine", 0.05)
    assert path.points[:, 1].max() == pytest.approx(0.5, abs=1e-3)  # peak-to-peak 2 A
    assert path.points[:, 1].min() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(path.points[-1], [5.0, 0.0], atol=1e-9)


def test_circle_turns_left_around_its_centre():
    path = make_path("circle")
    r = np.hypot(path.points[:, 0], path.points[:, 1] - 1.0)
    np.testing.assert_allclose(r, 1.0, atol=1e-3)
    assert path.points[5, 1] > 0.0  # first quarter is left of the start heading


def test_figure8_is_a_left_circle_then_a_right_circle():
    path = make_path("figure-8")
    half = len(path) // 2
    assert path.points[: half // 2, 1].max() > 0.0
    assert path.points[half + 2 : half + half // 2, 1].max() < 0.0


def test_path_params_change_the_shapes():
    params = PathConfig(straight_length=1.0, circle_radius=0.5)
    assert make_path("straight", params=params).length == pytest.approx(1.0)
    assert make_path("circle", params=params).length == pytest.approx(math.pi, rel=2e-3)


def test_resample_keeps_ends_and_even_steps():
    out = resample(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 0.25)
    assert len(out) == 9
    np.testing.assert_allclose(out[0], [0, 0])
    np.testing.assert_allclose(out[-1], [1, 1])
    np.testing.assert_allclose(out[4], [1, 0])


def test_cross_track_is_positive_left_of_the_path():
    path = make_path("straight")
    assert path.cross_track((1.0, 0.2)) == pytest.approx(0.2)
    assert path.cross_track((1.0, -0.3)) == pytest.approx(-0.3)


def test_cross_track_inside_a_left_circle_is_positive():
    path = make_path("circle")
    assert path.cross_track((0.0, 0.1)) == pytest.approx(0.1, abs=1e-3)
    assert path.cross_track((0.0, -0.1)) == pytest.approx(-0.1, abs=1e-3)


def test_cross_track_many_matches_single_queries():
    path = make_path("figure-8")
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2, 2, size=(200, 2))
    expected = [path.cross_track(p) for p in pts]
    np.testing.assert_allclose(path.cross_track_many(pts, chunk=64), expected, atol=1e-12)


def test_point_at_extends_along_the_end_tangent():
    path = make_path("straight")
    np.testing.assert_allclose(path.point_at(3.5), [3.5, 0.0])
    np.testing.assert_allclose(path.point_at(1.25), [1.25, 0.0])


def test_path_rejects_repeated_consecutive_points():
    with pytest.raises(ValueError, match="consecutive points"):
        Path2D(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]))


def test_unknown_path_name_lists_the_names():
    with pytest.raises(ConfigError, match="straight, sine, circle, figure-8"):
        make_path("spiral")


# --- CSV waypoint files --------------------------------------------------------------------------


def _write(tmp_path, text):
    f = tmp_path / "waypoints.csv"
    f.write_text(text)
    return f


def test_csv_file_is_read_and_resampled(tmp_path):
    f = _write(tmp_path, "x,y\n0,0\n1,0\n1,1\n")
    path = make_path(str(f), 0.5)
    assert len(path) == 5
    assert path.length == pytest.approx(2.0)
    assert path.start_pose.yaw == 0.0


def test_csv_path_starts_where_its_first_points_say(tmp_path):
    f = _write(tmp_path, "x , y\n1,1\n1,2\n")
    start = make_path(str(f)).start_pose
    assert (start.x, start.y) == (1.0, 1.0)
    assert start.yaw == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("0,0\n1,0\n", 1, "header"),
        ("a,b\n0,0\n1,0\n", 1, "header"),
        ("x,y\n0,0\n1,zero\n", 3, "non-numeric"),
        ("x,y\n0,0\n1\n", 3, "2 cells"),
        ("x,y\n0,0\n", 2, "at least 2 points"),
        ("x,y\n", 1, "at least 2 points"),
        ("", 1, "header"),
        ("x,y\n0,0\n1,0\n1,0\n2,0\n", 4, "duplicate"),
        ("x,y\n0,0\n\n1,nan\n", 4, "non-finite"),
    ],
)
def test_malformed_csv_names_file_and_line(tmp_path, text, line, words):
    f = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        make_path(str(f))
    assert err.value.source == str(f)
    assert err.value.key == f"line {line}"
    assert str(f) in str(err.value)
    assert f"line {line}" in str(err.value)
    assert words in str(err.value)


def test_missing_csv_file_names_the_file(tmp_path):
    missing = tmp_path / "nope.csv"
    with pytest.raises(ConfigError, match="not found") as err:
        make_path(str(missing))
    assert str(missing) in str(err.value)


def test_local_projection_matches_the_nearest_point_of_that_stretch():
    path = make_path("figure-8")
    rng = np.random.default_rng(1)
    for p in rng.uniform(-2, 2, size=(100, 2)):
        lo = int(rng.integers(0, len(path) - 8))
        stretch = Path2D(path.points[lo : lo + 8])  # segments lo .. lo + 6
        proj = path.project(p, lo, lo + 6)
        assert proj.cross_track == pytest.approx(stretch.cross_track(p), abs=1e-12)
        assert lo <= proj.segment <= lo + 6
        assert math.dist(proj.point, p) == pytest.approx(abs(proj.cross_track), abs=1e-12)
