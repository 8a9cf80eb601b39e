"""Metrics of an open-loop walk, computed from a recorded trajectory (pure functions)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.rotations import quat_to_rpy


def convex_hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull (monotone chain) of 2-D points."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def support_margin(com_xy: np.ndarray | tuple, contacts_xy: np.ndarray | list) -> float:
    """Signed distance (m) of the CoM projection inside the support polygon (negative outside).

    Fewer than three feet on the ground give no polygon with area: the margin is -inf.
    """
    pts = [(float(p[0]), float(p[1])) for p in contacts_xy]
    if len(pts) < 3:
        return -math.inf
    hull = convex_hull(pts)
    if len(hull) < 3:
        return -math.inf
    return polygon_margin(float(com_xy[0]), float(com_xy[1]), hull)


def polygon_margin(cx: float, cy: float, ccw: list[tuple[float, float]]) -> float:
    """Signed distance of (cx, cy) inside the convex counter-clockwise polygon ``ccw``.

    Plain floats: `salamander walk` evaluates this every tick.
    """
    if len(ccw) < 3:
        return -math.inf
    margin = math.inf
    n = len(ccw)
    for i in range(n):
        ax, ay = ccw[i]
        bx, by = ccw[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        norm = math.hypot(ex, ey)
        if norm == 0.0:
            continue
        # Inward normal of a counter-clockwise edge is (-ey, ex).
        d = ((cx - ax) * -ey + (cy - ay) * ex) / norm
        if d < margin:
            margin = d
    return margin


def _mask_groups(mask: np.ndarray):  # -> Iterator[(rows, kept point indices)]
    p = mask.shape[1]
    codes = mask.astype(np.int64) @ (1 << np.arange(p))
    for code in np.unique(codes):
        keep = [i for i in range(p) if code >> i & 1]
        if len(keep) >= 3:
            yield np.flatnonzero(codes == code), keep


def _ordered_margins(com_xy: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Margins (M,) of com (M, 2) inside the ordered polygons (M, K, 2), and whether each
    polygon is strictly convex counter-clockwise as ordered."""
    e = np.roll(poly, -1, axis=1) - poly
    norm = np.hypot(e[..., 0], e[..., 1])
    c = com_xy[:, None, :] - poly
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (c[..., 0] * -e[..., 1] + c[..., 1] * e[..., 0]) / norm
    d[norm == 0.0] = np.inf  # a zero-length edge bounds nothing
    en = np.roll(e, -1, axis=1)
    convex = np.all(e[..., 0] * en[..., 1] - e[..., 1] * en[..., 0] > 0.0, axis=1)
    return d.min(axis=1), convex


def ordered_polygon_margins(
    com_xy: np.ndarray, points_xy: np.ndarray, mask: np.ndarray
) -> np.ndarray:
    """:func:`polygon_margin` for many samples at once: (N,) margins of ``com_xy`` (N, 2) inside
    the polygon of the points (N, P, 2) where ``mask`` (N, P) is set, taken in the given
    (counter-clockwise, convex) order. Fewer than three points give -inf."""
    out = np.full(len(mask), -np.inf)
    for rows, keep in _mask_groups(mask):
        out[rows] = _ordered_margins(com_xy[rows], points_xy[rows][:, keep])[0]
    return out


def support_margins(com_xy: np.ndarray, points_xy: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """:func:`support_margin` for many samples: (N,) margins inside the convex hull of the points
    (N, P, 2) where ``mask`` (N, P) is set. Points given in counter-clockwise order are their own
    hull when that polygon is strictly convex; the other samples get the exact hull."""
    out = np.full(len(mask), -np.inf)
    for rows, keep in _mask_groups(mask):
        margin, convex = _ordered_margins(com_xy[rows], points_xy[rows][:, keep])
        out[rows] = margin
        for r in rows[~convex]:
            out[r] = support_margin(com_xy[r], points_xy[r][mask[r]])
    return out


@dataclass(frozen=True)
class WalkMetrics:
    """What `salamander walk` reports."""

    distance_m: float
    lateral_m: float
    yaw_rad: float
    speed_mps: float
    fell: bool
    sway_rms_m: float
    com_in_support: float
    min_support_margin_m: float
    turn_radius_m: float
    clamped: int
    seconds: float
    rtf: float


def walk_metrics(
    t: np.ndarray,
    xy: np.ndarray,
    quat: np.ndarray,
    margins: np.ndarray,
    clamped: int,
    wall_s: float,
    gait_period_s: float,
    fall_angle: float = math.radians(30.0),
) -> WalkMetrics:
    """Metrics from trunk positions ``xy`` (N, 2), orientations (N, 4) and support margins (N,).

    Distances are in the start heading's frame; sway is the RMS lateral deviation of the trunk
    centre about its moving average over one gait cycle (its mean path).
    """
    rpy = np.array([quat_to_rpy(q) for q in quat])
    yaw0 = rpy[0, 2]
    c, s = math.cos(yaw0), math.sin(yaw0)
    d = xy - xy[0]
    fwd = d[:, 0] * c + d[:, 1] * s
    lat = -d[:, 0] * s + d[:, 1] * c
    yaw = np.unwrap(rpy[:, 2]) - yaw0
    fell = bool(np.any(np.abs(rpy[:, 0]) > fall_angle) or np.any(np.abs(rpy[:, 1]) > fall_angle))
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    path_len = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    dt = duration / (len(t) - 1) if len(t) > 1 else 1.0
    sway = _sway_rms(xy, round(gait_period_s / dt))
    turn = abs(path_len / yaw[-1]) if abs(yaw[-1]) > 1e-3 else math.inf
    return WalkMetrics(
        distance_m=float(fwd[-1]),
        lateral_m=float(lat[-1]),
        yaw_rad=float(yaw[-1]),
        speed_mps=float(np.hypot(d[-1, 0], d[-1, 1]) / duration) if duration > 0 else 0.0,
        fell=fell,
        sway_rms_m=sway,
        com_in_support=float(np.mean(margins > 0.0)) if len(margins) else 0.0,
        min_support_margin_m=float(np.min(margins)) if len(margins) else -math.inf,
        turn_radius_m=turn,
        clamped=int(clamped),
        seconds=duration,
        rtf=duration / wall_s if wall_s > 0 else math.inf,
    )


def _sway_rms(xy: np.ndarray, window: int) -> float:
    """RMS lateral distance of the points from their moving average over ``window`` samples."""
    if len(xy) < 2 * window + 2 or window < 1:
        return 0.0
    kernel = np.ones(window) / window
    mean = np.column_stack([np.convolve(xy[:, i], kernel, mode="valid") for i in range(2)])
    half = window // 2
    pts = xy[half : half + len(mean)]
    tangent = np.gradient(mean, axis=0)
    norm = np.linalg.norm(tangent, axis=1, keepdims=True)
    ok = norm[:, 0] > 1e-9
    if not ok.any():
        return float(np.sqrt(np.mean(np.sum((pts - mean) ** 2, axis=1))))
    tangent = tangent[ok] / norm[ok]
    dev = pts[ok] - mean[ok]
    lateral = dev[:, 0] * -tangent[:, 1] + dev[:, 1] * tangent[:, 0]
    return float(np.sqrt(np.mean(lateral**2)))
