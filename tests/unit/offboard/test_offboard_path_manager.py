"""Sliding window over the path: advance, never skipping an unpassed point, completion, padding."""

import math

import numpy as np
import pytest

from offboard.geometry import Pose2D
from offboard.path_manager import PathManager, WindowConfig
from offboard.paths import PATH_NAMES, make_path


def _drive(path, manager, offset=0.0, step=0.01):
    """Move a fake pose along the path (``offset`` m to its left) until the window completes."""
    indices = [manager.index]
    s = 0.0
    while not manager.completed and s < path.length + 1.0:
        p = path.point_at(s)
        ahead = path.point_at(s + 1e-3)
        yaw = math.atan2(ahead[1] - p[1], ahead[0] - p[0])
        pose = Pose2D(p[0] - offset * math.sin(yaw), p[1] + offset * math.cos(yaw), yaw)
        before = manager.index
        advanced = manager.update(pose)
        assert manager.index - before == advanced
        indices.append(manager.index)
        s += step
    return indices, s


@pytest.mark.parametrize("name", PATH_NAMES)
@pytest.mark.parametrize("offset", [0.0, 0.15, -0.15])
def test_driving_along_each_path_scans_every_point_and_completes(name, offset):
    path = make_path(name)
    manager = PathManager(path, WindowConfig(n=5, advance_distance=0.08))
    indices, s = _drive(path, manager, offset)
    assert manager.completed
    assert manager.progress == 1.0
    assert manager.index == len(path) - 1
    steps = np.diff(indices)
    assert np.all(steps >= 0)
    assert np.all(steps <= 1)  # a slow pose never jumps a point
    assert s <= path.length + 0.1  # it completes at the end, not later


def test_window_starts_at_the_first_point_and_holds_n_points():
    path = make_path("straight")
    manager = PathManager(path, WindowConfig(n=4))
    np.testing.assert_allclose(manager.window_world(), path.points[:4])
    assert manager.index == 0
    assert not manager.completed
    assert manager.progress == 0.0


def test_window_advances_within_advance_distance_of_first_point():
    path = make_path("straight")  # points every 0.1 m along +x
    manager = PathManager(path, WindowConfig(n=5, advance_distance=0.08))
    assert manager.update(Pose2D(-0.2, 0.0, 0.0)) == 0
    assert manager.update(Pose2D(-0.07, 0.0, 0.0)) == 1  # 0.07 m from point 0
    assert manager.index == 1
    assert manager.update(Pose2D(0.01, 0.0, 0.0)) == 0  # 0.09 m from point 1: not yet
    assert manager.update(Pose2D(0.03, 0.0, 0.0)) == 1


def test_window_advances_past_points_the_robot_has_passed_far_from_the_path():
    path = make_path("straight")
    manager = PathManager(path, WindowConfig(n=5, advance_distance=0.08))
    # 0.5 m off the path, beyond points 0..3 (x = 0.35): all four are passed, point 4 is not.
    assert manager.update(Pose2D(0.35, 0.5, 0.0)) == 4
    assert manager.index == 4


def test_window_does_not_skip_points_the_robot_has_not_passed():
    path = make_path("straight")
    manager = PathManager(path, WindowConfig(n=5, advance_distance=0.08))
    manager.update(Pose2D(-0.5, 1.0, 0.0))  # far to the side, behind the start
    assert manager.index == 0
    manager.update(Pose2D(1.91, 0.0, 0.0))  # jumps ahead: over the passed and reached points
    assert manager.index == 20  # point 20 (x = 2.0), 0.09 m ahead, stays first


def test_window_is_padded_with_the_last_point_at_the_end():
    path = make_path("straight")
    manager = PathManager(path, WindowConfig(n=5, advance_distance=0.08))
    manager.update(Pose2D(2.75, 0.0, 0.0))
    assert manager.index == 29  # of 31 points
    window = manager.window_world()
    assert window.shape == (5, 2)
    np.testing.assert_allclose(window[0], path.points[29])
    np.testing.assert_allclose(window[1:], np.repeat(path.points[-1:], 4, axis=0))


def test_completion_needs_the_last_point_reached():
    path = make_path("straight")
    manager = PathManager(path, WindowConfig(n=5, advance_distance=0.08))
    manager.update(Pose2D(2.85, 0.0, 0.0))
    assert manager.index == len(path) - 1
    assert not manager.completed
    assert manager.update(Pose2D(2.95, 0.0, 0.0)) == 0
    assert manager.completed
    assert manager.update(Pose2D(5.0, 0.0, 0.0)) == 0  # completed: the window stays


def test_closed_circle_does_not_complete_at_the_start():
    path = make_path("circle")  # last point == first point
    manager = PathManager(path)
    manager.update(Pose2D(0.0, 0.0, 0.0))
    assert not manager.completed
    assert manager.index <= 1


def test_window_in_robot_frame_is_the_world_window_transformed():
    path = make_path("straight")
    manager = PathManager(path, WindowConfig(n=3))
    pose = Pose2D(0.0, 0.1, math.pi / 2)  # facing +y, 0.1 m left of the path
    manager.update(pose)
    w = manager.window_robot(pose)
    # World points (x, 0) are 0.1 m behind this robot and x to its right.
    np.testing.assert_allclose(w[:, 0], -0.1, atol=1e-12)
    np.testing.assert_allclose(w[:, 1], -manager.window_world()[:, 0], atol=1e-12)


def test_reset_returns_to_the_start():
    path = make_path("straight")
    manager = PathManager(path)
    manager.update(Pose2D(3.0, 0.0, 0.0))
    assert manager.completed
    manager.reset()
    assert manager.index == 0
    assert not manager.completed


def test_non_finite_pose_does_not_move_the_window():
    manager = PathManager(make_path("straight"))
    assert manager.update(Pose2D(math.nan, 0.0, 0.0)) == 0
    assert manager.index == 0
