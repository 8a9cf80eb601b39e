"""Turning table: walk circles per (stride difference, spine offset), fit radius, fit a model.

Pure estimation (:func:`fit_circle`, :func:`measure_turn`, :func:`fit_turning_model`,
:func:`spine_for_radius`) is separate from :func:`walk_turn`, which drives a robot with any pose
source (the simulator's trunk pose, or mocap on the real robot).

Curvature is signed: positive turns left (counter-clockwise seen from above, yaw increasing);
on this robot ``left > right`` and a positive spine offset both turn right (negative curvature).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from calibration.errors import CalibrationRefusedError
from hal.calibration import TurningModel, TurningSection, TurnRow


@dataclass(frozen=True)
class TurningGuards:
    """Limits a turning table must meet before it is written."""

    min_rows: int = 4
    max_relative_error: float = 0.15  # model vs measured radius, on rows that really turn
    max_fit_rms_m: float = 0.05  # circle fit residual of the smoothed path
    min_sweep_rad: float = math.radians(20.0)  # below this, curvature comes from yaw rate / speed
    straight_radius_m: float = 20.0  # rows with a larger radius do not count in relative errors


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (valid part only): removes gait sway."""
    if window <= 1:
        return np.asarray(values, dtype=float)
    kernel = np.ones(window) / window
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        return np.convolve(arr, kernel, mode="valid")
    return np.stack([np.convolve(arr[:, i], kernel, mode="valid") for i in range(arr.shape[1])], 1)


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares circle through 2-D points: (centre, radius, RMS radial residual).

    Algebraic (Kasa) fit refined by a few Gauss-Newton steps on the geometric distance.
    """
    pts = np.asarray(xy, dtype=float)
    if len(pts) < 3:
        raise CalibrationRefusedError(f"a circle fit needs at least 3 points, got {len(pts)}")
    mean = pts.mean(axis=0)
    p = pts - mean
    a = np.c_[2.0 * p, np.ones(len(p))]
    b = (p**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    c = sol[:2]
    r = math.sqrt(max(sol[2] + c @ c, 1e-12))
    for _ in range(10):
        d = p - c
        dist = np.linalg.norm(d, axis=1)
        dist = np.where(dist < 1e-12, 1e-12, dist)
        res = dist - r
        jac = np.c_[-d / dist[:, None], -np.ones(len(p))]
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        c, r = c + step[:2], r + step[2]
        if np.linalg.norm(step) < 1e-9:
            break
    rms = float(np.sqrt(np.mean((np.linalg.norm(p - c, axis=1) - r) ** 2)))
    return c + mean, float(abs(r)), rms


def measure_turn(
    t: np.ndarray,
    xy: np.ndarray,
    yaw: np.ndarray,
    left: float,
    right: float,
    spine: float,
    gait_period_s: float,
    transient_s: float = 5.0,
    guards: TurningGuards | None = None,
) -> TurnRow:
    """One table row from a trunk trajectory (t s, xy m, yaw rad) walked with a fixed command."""
    g = guards or TurningGuards()
    t, xy = np.asarray(t, dtype=float), np.asarray(xy, dtype=float)
    yaw = np.unwrap(np.asarray(yaw, dtype=float))
    keep = t >= t[0] + transient_s
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    window = max(1, round(gait_period_s / dt)) if dt > 0 else 1
    if keep.sum() < 2 * window + 3:
        raise CalibrationRefusedError(
            f"turn ({left:g}, {right:g}, {spine:g}): too few samples after the {transient_s:g} s "
            f"transient ({int(keep.sum())}); walk at least {transient_s + 3 * gait_period_s:.0f} s"
        )
    ts, ps, ys = smooth(t[keep], window), smooth(xy[keep], window), smooth(yaw[keep], window)
    duration = float(ts[-1] - ts[0])
    yaw_rate = float(np.polyfit(ts, ys, 1)[0])
    path = float(np.sum(np.linalg.norm(np.diff(ps, axis=0), axis=1)))
    speed = path / duration
    sweep = abs(float(ys[-1] - ys[0]))
    if sweep >= g.min_sweep_rad:
        _, radius, rms = fit_circle(ps)
        curvature = math.copysign(1.0 / radius, yaw_rate)
    else:
        # A short arc fixes no centre; heading change per distance is the better estimate.
        curvature = yaw_rate / speed if speed > 0 else 0.0
        radius = 1.0 / abs(curvature) if curvature else 1e9
        rms = 0.0
    return TurnRow(
        left_m=float(left),
        right_m=float(right),
        spine_rad=float(spine),
        curvature_per_m=float(curvature),
        radius_m=float(min(radius, 1e9)),
        yaw_rate_rad_s=yaw_rate,
        speed_mps=float(speed),
        fit_rms_m=float(rms),
        seconds=float(t[-1] - t[0]),
    )


def predict_curvature(model: TurningModel, left: float, right: float, spine: float) -> float:
    """Model curvature (1/m, positive = left turn) for a command."""
    return model.curvature0 + model.per_stride_difference * (left - right) + model.per_spine * spine


def predict_radius(model: TurningModel, left: float, right: float, spine: float) -> float:
    """Model turn radius (m, unsigned; inf when the model predicts straight)."""
    k = predict_curvature(model, left, right, spine)
    return 1.0 / abs(k) if k != 0.0 else math.inf


def spine_for_radius(
    model: TurningModel, radius_m: float, stride_difference_m: float = 0.0, spine_max: float = 0.3
) -> float:
    """Eq. 13's spine offset phi0 for a signed radius (m, + = left turn) at a stride difference."""
    if radius_m == 0.0 or not math.isfinite(radius_m):
        raise ValueError(f"radius must be finite and non-zero, got {radius_m}")
    if model.per_spine == 0.0:
        raise ValueError("the turning model has no spine term; recalibrate with spine offsets")
    phi = 1.0 / radius_m - model.curvature0 - model.per_stride_difference * stride_difference_m
    phi /= model.per_spine
    if abs(phi) > spine_max:
        raise ValueError(
            f"radius {radius_m:g} m needs spine offset {phi:.3f} rad, beyond the limit "
            f"{spine_max:g} rad; use a stride difference as well or a larger radius"
        )
    return phi


def _check_monotonic(rows: Sequence[TurnRow]) -> None:
    """Curvature must change one way along each variable while the other is held."""
    groups: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for r in rows:
        groups.setdefault(("spine", round(r.spine_rad, 6)), []).append(
            (r.stride_difference_m, r.curvature_per_m)
        )
        groups.setdefault(("stride difference", round(r.stride_difference_m, 6)), []).append(
            (r.spine_rad, r.curvature_per_m)
        )
    for (held, value), pts in groups.items():
        if len(pts) < 3 and len({round(x, 6) for x, _ in pts}) < 2:
            continue
        pts.sort()
        steps = np.sign(np.diff([k for _, k in pts]))
        if len(steps) and not (np.all(steps > 0) or np.all(steps < 0)):
            varied = "spine offset" if held == "stride difference" else "stride difference"
            raise CalibrationRefusedError(
                f"turning table is not monotonic: at {held} {value:g}, curvature against "
                f"{varied} goes {', '.join(f'{x:g}->{k:.3f}/m' for x, k in pts)}; re-walk those "
                "commands (slipping feet? obstacle?) or use commands further apart"
            )


def fit_turning_model(rows: Sequence[TurnRow], guards: TurningGuards | None = None) -> TurningModel:
    """Least-squares curvature model over the table, refused when implausible (see guards)."""
    g = guards or TurningGuards()
    if len(rows) < g.min_rows:
        raise CalibrationRefusedError(
            f"turning table has {len(rows)} rows; at least {g.min_rows} are needed "
            "(several stride differences and several spine offsets)"
        )
    for r in rows:
        if r.fit_rms_m > g.max_fit_rms_m:
            raise CalibrationRefusedError(
                f"turn ({r.left_m:g}, {r.right_m:g}, {r.spine_rad:g}): circle fit residual "
                f"{r.fit_rms_m * 1000:.0f} mm exceeds {g.max_fit_rms_m * 1000:.0f} mm; the path is "
                "not a circle (robot fell, slipped or hit something): re-walk it"
            )
    ds = np.array([r.stride_difference_m for r in rows])
    phi = np.array([r.spine_rad for r in rows])
    for name, col in (("stride difference", ds), ("spine offset", phi)):
        if len({round(v, 6) for v in col}) < 2:
            raise CalibrationRefusedError(
                f"every turn has the same {name}; its effect cannot be fitted: add commands "
                f"with at least two values of {name}"
            )
    _check_monotonic(rows)
    k = np.array([r.curvature_per_m for r in rows])
    a = np.c_[np.ones(len(rows)), ds, phi]
    coef, *_ = np.linalg.lstsq(a, k, rcond=None)
    mean_stride = float(np.mean([(r.left_m + r.right_m) / 2.0 for r in rows]))
    model = TurningModel(float(coef[0]), float(coef[1]), float(coef[2]), mean_stride, 0.0)
    err = relative_errors(model, rows, g.straight_radius_m)
    worst = max(err.values(), default=0.0)
    if worst > g.max_relative_error:
        bad = max(err, key=lambda i: err[i])
        r = rows[bad]
        raise CalibrationRefusedError(
            f"turning model misses the measured radius of ({r.left_m:g}, {r.right_m:g}, "
            f"{r.spine_rad:g}) by {worst:.0%} (allowed {g.max_relative_error:.0%}); the linear "
            "model does not hold over these commands: narrow the range or re-walk"
        )
    return TurningModel(
        model.curvature0, model.per_stride_difference, model.per_spine, mean_stride, float(worst)
    )


def relative_errors(
    model: TurningModel, rows: Sequence[TurnRow], straight_radius_m: float = 20.0
) -> dict[int, float]:
    """Per row index, |predicted - measured| / measured radius, for rows that really turn."""
    out = {}
    for i, r in enumerate(rows):
        if r.radius_m > straight_radius_m:
            continue
        pred = predict_radius(model, r.left_m, r.right_m, r.spine_rad)
        out[i] = abs(pred - r.radius_m) / r.radius_m
    return out


PoseFn = Callable[[], tuple[float, np.ndarray, float]]


def walk_turn(
    step: Callable[[float, float, float], None],
    pose: PoseFn,
    left: float,
    right: float,
    spine: float,
    seconds: float,
    period: float,
    sample_every: int = 5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hold a command for ``seconds`` (``step`` advances one period) and record (t, xy, yaw)."""
    n = round(seconds / period)
    ts, xys, yaws = [], [], []
    for k in range(n):
        step(left, right, spine)
        if k % sample_every == 0:
            t, xy, yaw = pose()
            ts.append(t)
            xys.append(np.asarray(xy, dtype=float)[:2])
            yaws.append(yaw)
    return np.array(ts), np.array(xys), np.array(yaws)


def turning_section(
    rows: Sequence[TurnRow], model: TurningModel, procedure: str, date: str
) -> TurningSection:
    """The calibration-file section for a table and its model."""
    return TurningSection(procedure=procedure, date=date, rows=list(rows), model=model)
