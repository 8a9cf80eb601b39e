"""start_beside: the Fig. 5 start offsets, to the left of the path's start heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.evaluation import start_beside
from offboard.paths import Path2D


def test_a_positive_offset_starts_left_of_a_path_heading_north():
    path = Path2D(np.array([[1.0, 2.0], [1.0, 3.0]]), start_yaw=math.pi / 2)
    start = start_beside(path, 0.2, 0.1)
    assert (start.x, start.y) == pytest.approx((0.8, 2.0))
    assert start.yaw == pytest.approx(math.pi / 2 + 0.1)


def test_zero_offset_is_the_path_start():
    path = Path2D(np.array([[0.0, 0.0], [1.0, 0.0]]), start_yaw=0.0)
    start = start_beside(path)
    assert (start.x, start.y, start.yaw) == pytest.approx((0.0, 0.0, 0.0))
