"""The mocap mock places the simulated world in the mocap frame (robots side by side)."""

from __future__ import annotations

import numpy as np

from hal.types import Pose
from simulation.mocap_stream import MocapMock, SimMocapConfig


def test_the_world_offset_moves_the_reported_position_only() -> None:
    mock = MocapMock(SimMocapConfig(world_x_m=0.5, world_y_m=2.0), np.random.default_rng(0))
    quat = np.array([0.9238795, 0.0, 0.0, 0.3826834])
    mock.capture(0.0, Pose(0.0, np.array([1.0, 0.1, 0.2]), quat))
    (frame,) = mock.ready(0.0)
    np.testing.assert_allclose(frame.position, [1.5, 2.1, 0.2])
    np.testing.assert_allclose(frame.quaternion, quat)


def test_each_robot_of_a_fleet_gets_its_own_lane(tmp_path) -> None:
    import argparse

    from offboard.paths import read_waypoints
    from salamander.commands.demo_fleet import LANE_M, lane_path, robot_ids

    ids = robot_ids("sal", 3)
    assert ids == ["sal-1", "sal-2", "sal-3"]
    args = argparse.Namespace(config=None, path="straight")
    points = read_waypoints(lane_path(args, ids, "sal-3", tmp_path))
    np.testing.assert_allclose(points[:, 1], 2 * LANE_M)
    assert points[0, 0] == 0.0
