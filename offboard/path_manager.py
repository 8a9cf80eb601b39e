"""The sliding window over the discretized path (paper eq. 2-3): advance and completion."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.geometry import Pose2D
from offboard.paths import Path2D
from typedconfig import bounded


@dataclass(frozen=True)
class WindowConfig:
    """Sliding window (eq. 2-3): n points; advance within ``advance_distance`` (m) of the first."""

    # With spacing 0.1 m the first point sits 0.08-0.18 m ahead and the last ~0.5 m ahead.
    n: int = bounded(5, 1, 64)
    advance_distance: float = bounded(0.08, 0.0, 5.0)


class PathManager:
    """A window of n consecutive path points whose first point is ``index``.

    The window advances past its first point when the robot comes within ``advance_distance`` of
    it or has passed it (the robot lies beyond the line through the point normal to the path's
    tangent there), one point at a time, so no point is skipped before it is reached or passed.
    The path is complete when the last point has been reached or passed. Past the end of the path
    the window repeats the last point.
    """

    def __init__(self, path: Path2D, cfg: WindowConfig | None = None) -> None:
        self.path = path
        self.cfg = cfg if cfg is not None else WindowConfig()
        n = self.cfg.n
        pts = path.points
        padded = np.vstack((pts, np.repeat(pts[-1:], n - 1, axis=0)))
        padded.setflags(write=False)
        self._padded = padded
        self._padded_list = [(float(px), float(py)) for px, py in padded]
        self._pts = [tuple(map(float, p)) for p in pts]
        self._tan = [tuple(map(float, path.tangent_at(i))) for i in range(len(path))]
        self._last = len(path) - 1
        self._d2 = self.cfg.advance_distance**2
        self.reset()

    def reset(self) -> None:
        """Back to the first point of the path, not completed."""
        self._index = 0
        self._completed = False

    @property
    def index(self) -> int:
        """Index of the window's first point in the path."""
        return self._index

    @property
    def completed(self) -> bool:
        """True once every path point has been reached or passed."""
        return self._completed

    @property
    def progress(self) -> float:
        """Fraction of the path points scanned, 0 at the start, 1 when completed."""
        return (self._index + self._completed) / (self._last + 1)

    def _reached(self, i: int, x: float, y: float) -> bool:
        px, py = self._pts[i]
        dx, dy = x - px, y - py
        if dx * dx + dy * dy <= self._d2:
            return True
        tx, ty = self._tan[i]
        return dx * tx + dy * ty > 0.0

    def update(self, pose: Pose2D) -> int:
        """Advance the window for the robot at ``pose``; returns how many points it advanced."""
        if self._completed:
            return 0
        x, y = pose.x, pose.y
        advanced = 0
        while self._reached(self._index, x, y):
            if self._index == self._last:
                self._completed = True
                break
            self._index += 1
            advanced += 1
        return advanced

    def window_world(self) -> np.ndarray:
        """The window's n points in the world frame (n, 2), read-only."""
        return self._padded[self._index : self._index + self.cfg.n]

    def window_robot(self, pose: Pose2D) -> np.ndarray:
        """The window's n points in the robot frame of ``pose`` (n, 2): eq. 2-3."""
        return np.array(self.window_robot_flat(pose)).reshape(self.cfg.n, 2)

    def window_robot_flat(self, pose: Pose2D) -> list[float]:
        """:meth:`window_robot` as the flat list x1, y1, ..., xn, yn of floats."""
        # Same as world_to_robot(pose, self.window_world()), in plain floats: 4x faster at n = 5.
        c = math.cos(pose.yaw)
        s = math.sin(pose.yaw)
        x, y = pose.x, pose.y
        flat = []
        for px, py in self._padded_list[self._index : self._index + self.cfg.n]:
            dx = px - x
            dy = py - y
            flat.append(c * dx + s * dy)
            flat.append(c * dy - s * dx)
        return flat
