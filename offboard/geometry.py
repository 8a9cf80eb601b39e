"""Planar geometry: robot poses in the world (mocap) frame and the world-to-robot transform.

World frame: the mocap's, z up. Robot frame: x forward, y left, z up (REP 103).
"""

from __future__ import annotations

import math

import numpy as np

from hal.types import Pose2D

__all__ = ["Pose2D", "robot_to_world", "world_to_robot"]


def world_to_robot(pose: Pose2D, points: np.ndarray) -> np.ndarray:
    """World-frame points (N, 2) expressed in the robot frame of ``pose`` (N, 2)."""
    c = math.cos(pose.yaw)
    s = math.sin(pose.yaw)
    d = np.asarray(points, dtype=float) - (pose.x, pose.y)
    # Rows times R(yaw) = R(-yaw) applied to each column vector.
    return d @ np.array(((c, -s), (s, c)))


def robot_to_world(pose: Pose2D, points: np.ndarray) -> np.ndarray:
    """Robot-frame points (N, 2) of ``pose`` expressed in the world frame (N, 2)."""
    c = math.cos(pose.yaw)
    s = math.sin(pose.yaw)
    return np.asarray(points, dtype=float) @ np.array(((c, s), (-s, c))) + (pose.x, pose.y)
