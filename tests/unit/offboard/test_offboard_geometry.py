"""Robot-frame transform and angle wrapping (world = mocap frame; robot x forward, y left)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.rotations import wrap_angle
from hal.types import Pose
from offboard.geometry import Pose2D, robot_to_world, world_to_robot


def test_point_ahead_of_robot_at_origin_facing_x_is_on_robot_x_axis():
    out = world_to_robot(Pose2D(0.0, 0.0, 0.0), np.array([[1.0, 0.0]]))
    np.testing.assert_allclose(out, [[1.0, 0.0]])


def test_robot_facing_plus_y_sees_world_plus_x_on_its_right():
    out = world_to_robot(Pose2D(0.0, 0.0, math.pi / 2), np.array([[1.0, 0.0], [0.0, 2.0]]))
    np.testing.assert_allclose(out, [[0.0, -1.0], [2.0, 0.0]], atol=1e-12)


def test_translated_and_rotated_robot_matches_hand_computation():
    # Robot at (1, 2) facing 45 deg: the world point (2, 3) is sqrt(2) straight ahead,
    # the world point (0, 3) is sqrt(2) to its left.
    pose = Pose2D(1.0, 2.0, math.pi / 4)
    out = world_to_robot(pose, np.array([[2.0, 3.0], [0.0, 3.0]]))
    np.testing.assert_allclose(out, [[math.sqrt(2), 0.0], [0.0, math.sqrt(2)]], atol=1e-12)


def test_robot_facing_minus_x_sees_points_behind_it_ahead():
    out = world_to_robot(Pose2D(1.0, 0.0, math.pi), np.array([[0.0, 0.5]]))
    np.testing.assert_allclose(out, [[1.0, -0.5]], atol=1e-12)


@given(
    st.floats(-100, 100),
    st.floats(-100, 100),
    st.floats(-10, 10),
    st.floats(-100, 100),
    st.floats(-100, 100),
)
def test_robot_to_world_inverts_world_to_robot(x, y, yaw, px, py):
    pose = Pose2D(x, y, yaw)
    back = robot_to_world(pose, world_to_robot(pose, np.array([[px, py]])))
    np.testing.assert_allclose(back, [[px, py]], atol=1e-9)


@pytest.mark.parametrize(
    ("angle", "expected"),
    [
        (0.0, 0.0),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (3 * math.pi / 2, -math.pi / 2),
        (-7.0, -7.0 + 2 * math.pi),
    ],
)
def test_wrap_angle_maps_into_minus_pi_to_pi(angle, expected):
    assert wrap_angle(angle) == pytest.approx(expected)


@given(st.floats(-1e6, 1e6))
def test_wrap_angle_is_in_range_and_equivalent(angle):
    w = wrap_angle(angle)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(angle), abs=1e-6)
    assert math.sin(w) == pytest.approx(math.sin(angle), abs=1e-6)


def test_pose2d_from_3d_pose_takes_position_and_yaw():
    half = math.pi / 8  # yaw pi/4 about z
    pose = Pose(
        0.0, np.array([1.0, 2.0, 0.1]), np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
    )
    p2 = Pose2D.from_pose(pose)
    assert (p2.x, p2.y) == (1.0, 2.0)
    assert p2.yaw == pytest.approx(math.pi / 4)
