"""Target paths: named shapes and waypoint CSV files, discretized into evenly spaced points.

Every named path starts at the origin heading +x (where the robot starts). A CSV file holds world
frame waypoints in metres under the header ``x,y``; the path starts at its first point.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from offboard.geometry import Pose2D
from typedconfig import ConfigError, bounded

PATH_NAMES = ("straight", "sine", "circle", "figure-8")

# Dense sampling of the analytic shapes before resampling to the configured spacing.
_DENSE_STEP_M = 0.002
# Consecutive CSV points closer than this (m) count as duplicates.
_DUPLICATE_M = 1e-9
# Projections onto more segments than this use numpy; fewer are faster in plain Python.
_NUMPY_MIN_SEGMENTS = 48
# Segments searched behind / ahead of the window's first point when projecting the robot onto the
# path: local, so a self-crossing path (figure-8) never snaps to the other branch. The robot has
# passed or reached point index - 1 and not passed point index, so its projection is normally on
# segment index - 1 or index.
SEARCH_BEHIND = 3
SEARCH_AHEAD = 3


@dataclass(frozen=True)
class PathConfig:
    """Discretization spacing and the shape parameters of the named paths (m)."""

    spacing: float = bounded(0.1, 0.01, 1.0)
    straight_length: float = bounded(3.0, 0.1, 100.0)
    sine_amplitude: float = bounded(0.25, 0.0, 10.0)
    sine_wavelength: float = bounded(2.5, 0.1, 100.0)
    sine_length: float = bounded(5.0, 0.1, 100.0)
    circle_radius: float = bounded(1.0, 0.05, 100.0)
    figure8_radius: float = bounded(0.8, 0.05, 100.0)


class Projection(NamedTuple):
    """The nearest point of a path polyline to a query point.

    ``segment`` indexes the segment (points[segment] -> points[segment + 1]), ``t`` in [0, 1] is the
    position along it, ``s`` the arc length (m), ``cross_track`` the signed distance (m, + when
    the query point is left of the path) and ``heading`` the segment's direction (rad).
    """

    segment: int
    t: float
    s: float
    cross_track: float
    heading: float
    point: tuple[float, float]


class Path2D:
    """A polyline of N >= 2 points (N, 2) in the world frame, evenly spaced by ``spacing`` (m)."""

    def __init__(
        self, points: np.ndarray, name: str = "path", start_yaw: float | None = None
    ) -> None:
        pts = np.array(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
            raise ValueError(f"path {name!r}: points must have shape (N >= 2, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"path {name!r}: points must be finite")
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(seg_len <= 0.0):
            raise ValueError(f"path {name!r}: consecutive points must differ")
        pts.setflags(write=False)
        self.points = pts
        self.name = name
        self._seg = seg
        self._seg_len = seg_len
        self._seg_len2 = seg_len * seg_len
        self._tangent = seg / seg_len[:, None]
        self._headings = np.arctan2(seg[:, 1], seg[:, 0])
        # Point tangents by central differences: exact on a circle, unlike either segment.
        chord = np.vstack((seg[:1], pts[2:] - pts[:-2], seg[-1:]))
        reversal = np.hypot(chord[:, 0], chord[:, 1]) <= 1e-12  # out-and-back: no central tangent
        chord[reversal] = np.vstack((seg, seg[-1:]))[reversal]
        self._point_tangent = chord / np.hypot(chord[:, 0], chord[:, 1])[:, None]
        self._point_heading = np.arctan2(chord[:, 1], chord[:, 0])
        self._start_yaw = float(self._point_heading[0]) if start_yaw is None else float(start_yaw)
        s = np.concatenate(([0.0], np.cumsum(seg_len)))
        s.setflags(write=False)
        self.s = s
        # Plain floats for the per-step queries: numpy costs more than the arithmetic on a few
        # segments (see benchmarks/bench_highlevel.py).
        self._s_list = s.tolist()
        self._seg_len_list = seg_len.tolist()
        self._heading_list = self._headings.tolist()
        self._seg_rows = [
            (
                float(a[0]),
                float(a[1]),
                float(d[0]),
                float(d[1]),
                float(l2),
                float(t[0]),
                float(t[1]),
            )
            for a, d, l2, t in zip(pts[:-1], seg, self._seg_len2, self._tangent, strict=True)
        ]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def __repr__(self) -> str:
        return f"Path2D({self.name!r}, {len(self)} points, {self.length:.3f} m)"

    @property
    def length(self) -> float:
        """Total arc length (m)."""
        return float(self.s[-1])

    @property
    def spacing(self) -> float:
        """Mean distance between consecutive points (m)."""
        return self.length / (len(self) - 1)

    @property
    def start_pose(self) -> Pose2D:
        """The first point, heading along the path there (named paths: +x)."""
        return Pose2D(float(self.points[0, 0]), float(self.points[0, 1]), self._start_yaw)

    def heading_at(self, index: int) -> float:
        """Tangent heading (rad) at point ``index`` (central difference; one-sided at the ends)."""
        return float(self._point_heading[min(max(index, 0), len(self) - 1)])

    def tangent_at(self, index: int) -> np.ndarray:
        """Unit tangent (2,) at point ``index``, as :meth:`heading_at`."""
        return self._point_tangent[min(max(index, 0), len(self) - 1)]

    def segment_heading(self, segment: int) -> float:
        """Direction (rad) of segment ``segment`` (points[segment] -> points[segment + 1])."""
        return float(self._headings[min(max(segment, 0), len(self._headings) - 1)])

    def point_at(self, s: float) -> np.ndarray:
        """The point (2,) at arc length ``s`` (m); beyond either end, along the end tangent."""
        return np.array(self.point_xy(s))

    def point_xy(self, s: float) -> tuple[float, float]:
        """:meth:`point_at` as a tuple of floats."""
        rows = self._seg_rows
        if s <= 0.0:
            ax, ay, _, _, _, tx, ty = rows[0]
            return ax + s * tx, ay + s * ty
        if s >= self._s_list[-1]:
            _, _, _, _, _, tx, ty = rows[-1]
            rest = s - self._s_list[-1]
            return float(self.points[-1, 0]) + rest * tx, float(self.points[-1, 1]) + rest * ty
        i = min(bisect.bisect_right(self._s_list, s) - 1, len(rows) - 1)
        ax, ay, _, _, _, tx, ty = rows[i]
        rest = s - self._s_list[i]
        return ax + rest * tx, ay + rest * ty

    def project(self, point: np.ndarray, lo: int = 0, hi: int | None = None) -> Projection:
        """Nearest point of segments ``lo`` .. ``hi`` (inclusive, default all) to ``point`` (2,)."""
        n_seg = len(self._seg_rows)
        lo = min(max(int(lo), 0), n_seg - 1)
        hi = n_seg - 1 if hi is None else min(max(int(hi), lo), n_seg - 1)
        px, py = float(point[0]), float(point[1])
        if hi - lo >= _NUMPY_MIN_SEGMENTS:
            return self._project_numpy(px, py, lo, hi)
        best_i, best_t, best_d2 = lo, 0.0, math.inf
        best_dx = best_dy = math.nan
        rows = self._seg_rows
        for i in range(lo, hi + 1):
            ax, ay, sx, sy, l2, _, _ = rows[i]
            dx = px - ax
            dy = py - ay
            t = (dx * sx + dy * sy) / l2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            ex = dx - t * sx
            ey = dy - t * sy
            d2 = ex * ex + ey * ey
            if d2 < best_d2:
                best_i, best_t, best_d2, best_dx, best_dy = i, t, d2, dx, dy
        return self._projection(best_i, best_t, best_dx, best_dy)

    def project_near(self, point: np.ndarray, index: int) -> Projection:
        """:meth:`project` onto the segments around path point ``index`` (the window's first)."""
        i = min(max(int(index), 0), len(self) - 1)
        return self.project(point, i - SEARCH_BEHIND, i + SEARCH_AHEAD)

    def _project_numpy(self, px: float, py: float, lo: int, hi: int) -> Projection:
        a = self.points[lo : hi + 1]
        seg = self._seg[lo : hi + 1]
        dx = px - a[:, 0]
        dy = py - a[:, 1]
        t = np.clip((dx * seg[:, 0] + dy * seg[:, 1]) / self._seg_len2[lo : hi + 1], 0.0, 1.0)
        ex = dx - t * seg[:, 0]
        ey = dy - t * seg[:, 1]
        k = int(np.argmin(ex * ex + ey * ey))
        return self._projection(lo + k, float(t[k]), float(dx[k]), float(dy[k]))

    def _projection(self, i: int, t: float, dx: float, dy: float) -> Projection:
        ax, ay, sx, sy, _, tx, ty = self._seg_rows[i]
        ex = dx - t * sx
        ey = dy - t * sy
        side = tx * dy - ty * dx
        dist = math.hypot(ex, ey)
        return Projection(
            i,
            t,
            self._s_list[i] + t * self._seg_len_list[i],
            dist if side >= 0.0 else -dist,
            self._heading_list[i],
            (ax + t * sx, ay + t * sy),
        )

    def cross_track(self, point: np.ndarray) -> float:
        """Signed distance (m, + left of the path) from ``point`` (2,) to the nearest path point."""
        return self.project(point).cross_track

    def cross_track_many(self, points: np.ndarray, chunk: int = 4096) -> np.ndarray:
        """Signed cross-track (M,) of many points (M, 2) against the whole polyline."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.empty(len(pts))
        a = self.points[:-1]
        for start in range(0, len(pts), chunk):
            p = pts[start : start + chunk]
            dx = p[:, None, 0] - a[None, :, 0]
            dy = p[:, None, 1] - a[None, :, 1]
            t = np.clip((dx * self._seg[:, 0] + dy * self._seg[:, 1]) / self._seg_len2, 0.0, 1.0)
            ex = dx - t * self._seg[:, 0]
            ey = dy - t * self._seg[:, 1]
            d2 = ex * ex + ey * ey
            k = np.argmin(d2, axis=1)
            rows = np.arange(len(p))
            side = self._tangent[k, 0] * dy[rows, k] - self._tangent[k, 1] * dx[rows, k]
            out[start : start + chunk] = np.where(side >= 0.0, 1.0, -1.0) * np.sqrt(d2[rows, k])
        return out


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points evenly spaced along the arc length of polyline ``points`` (N, 2).

    The step is the arc length divided by round(length / spacing), so both ends are kept and every
    step is within half a spacing of ``spacing``.
    """
    pts = np.asarray(points, dtype=float)
    if not spacing > 0.0:
        raise ValueError(f"spacing must be > 0 m, got {spacing!r}")
    seg_len = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate(([0.0], np.cumsum(seg_len)))
    n_steps = max(1, round(s[-1] / spacing))
    if np.array_equal(pts[0], pts[-1]):
        n_steps = max(n_steps, 3)  # a closed loop needs points between its coinciding ends
    targets = np.linspace(0.0, s[-1], n_steps + 1)
    out = np.column_stack((np.interp(targets, s, pts[:, 0]), np.interp(targets, s, pts[:, 1])))
    # An out-and-back spike between two samples can make them coincide: drop the repeat.
    keep = np.concatenate(([True], np.hypot(*np.diff(out, axis=0).T) > _DUPLICATE_M))
    return out[keep]


def _dense(length: float) -> np.ndarray:
    return np.linspace(0.0, 1.0, max(2, math.ceil(length / _DENSE_STEP_M) + 1))


def _straight(p: PathConfig) -> np.ndarray:
    u = _dense(p.straight_length) * p.straight_length
    return np.column_stack((u, np.zeros_like(u)))


def _sine(p: PathConfig) -> np.ndarray:
    # y = A (1 - cos(2 pi x / wavelength)): a sine of amplitude A that starts at the origin heading +x.
    x = _dense(p.sine_length * 2.0) * p.sine_length
    return np.column_stack(
        (x, p.sine_amplitude * (1.0 - np.cos(2.0 * math.pi * x / p.sine_wavelength)))
    )


def _circle_left(radius: float) -> np.ndarray:
    theta = _dense(2.0 * math.pi * radius) * 2.0 * math.pi
    return np.column_stack((radius * np.sin(theta), radius * (1.0 - np.cos(theta))))


def _circle(p: PathConfig) -> np.ndarray:
    return _circle_left(p.circle_radius)


def _figure8(p: PathConfig) -> np.ndarray:
    left = _circle_left(p.figure8_radius)
    right = left * (1.0, -1.0)  # the mirrored circle, turning right, also starts heading +x
    return np.vstack((left, right[1:]))


_SHAPES = {"straight": _straight, "sine": _sine, "circle": _circle, "figure-8": _figure8}


def read_waypoints(path: str | Path) -> np.ndarray:
    """Waypoints (N, 2) from a CSV file with header ``x,y``; errors name the file and line."""
    p = Path(path)
    source = str(p)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as exc:
        raise ConfigError(source, "", "path file not found (check the path)") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(source, "", f"cannot read the path file: {exc}") from exc
    rows: list[tuple[float, float]] = []
    header_seen = False
    last_line = 0
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        last_line = n
        cells = [c.strip() for c in line.split(",")]
        if not header_seen:
            if [c.lower() for c in cells] != ["x", "y"]:
                raise ConfigError(source, f"line {n}", f"expected the header 'x,y', got {line!r}")
            header_seen = True
            continue
        if len(cells) != 2:
            raise ConfigError(
                source, f"line {n}", f"expected 2 cells 'x,y', got {len(cells)}: {line!r}"
            )
        try:
            x, y = float(cells[0]), float(cells[1])
        except ValueError:
            raise ConfigError(
                source, f"line {n}", f"non-numeric cell in {line!r} (metres expected)"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ConfigError(source, f"line {n}", f"non-finite value in {line!r}")
        if rows and math.hypot(x - rows[-1][0], y - rows[-1][1]) <= _DUPLICATE_M:
            raise ConfigError(
                source, f"line {n}", f"duplicate of the previous point ({x}, {y}); remove it"
            )
        rows.append((x, y))
    if not header_seen:
        raise ConfigError(
            source, "line 1", "empty file; expected the header 'x,y' and at least 2 points"
        )
    if len(rows) < 2:
        raise ConfigError(source, f"line {last_line}", f"at least 2 points needed, got {len(rows)}")
    return np.array(rows)


def make_path(spec: str, spacing: float | None = None, params: PathConfig | None = None) -> Path2D:
    """The path named ``spec`` (one of PATH_NAMES) or read from CSV file ``spec``, resampled.

    ``spacing`` (m) defaults to ``params.spacing``; ``params`` to :class:`PathConfig` defaults.
    """
    params = params if params is not None else PathConfig()
    step = params.spacing if spacing is None else spacing
    if not (isinstance(step, int | float) and math.isfinite(step) and step > 0.0):
        raise ConfigError("path", "spacing", f"must be a finite number > 0 m, got {step!r}")
    shape = _SHAPES.get(spec)
    if shape is not None:
        return Path2D(resample(shape(params), step), name=spec, start_yaw=0.0)
    if spec.lower().endswith(".csv") or Path(spec).is_file():
        points = resample(read_waypoints(spec), step)
        if len(points) < 2:
            raise ConfigError(spec, "", f"the waypoints span less than the spacing {step} m")
        return Path2D(points, name=str(spec))
    raise ConfigError(
        "path", spec, f"unknown path; use one of {', '.join(PATH_NAMES)} or a CSV file (header x,y)"
    )
