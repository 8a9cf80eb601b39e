"""Comparing controllers fairly (pure): speed matching, gait-averaged error, sway floor, Pareto front.

- :func:`match_stride` finds the stride budget at which a measured quantity (completion time,
  walking speed) hits a target within a tolerance, from a callback, so a classical controller can
  be run at a learned policy's speed.
- :func:`gait_averaged` removes the gait's own sway from a cross-track series: the moving average
  over one gait cycle, beside the raw series' figures.
- :func:`sway_about_line` is the RMS distance of a trajectory from its best-fit straight line: on
  an open-loop straight walk, the floor no path follower can beat at that speed.
- :func:`phase_table` is a run's mean command per gait phase, to replay its gait open loop.
- :func:`pareto_front` and :func:`plot_pareto`: error against completion time, per path.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Default tolerance of :func:`match_stride`: the completion times match within 5 %.
MATCH_TOLERANCE = 0.05


@dataclass(frozen=True)
class StrideMatch:
    """Result of :func:`match_stride`: the stride whose measurement came closest to ``target``."""

    stride: float
    value: float
    target: float
    matched: bool  # within the tolerance
    trials: tuple[tuple[float, float], ...]  # (stride, value) in the order measured

    @property
    def relative_error(self) -> float:
        """(value - target) / target of the chosen stride."""
        return (self.value - self.target) / self.target


def _exponent(trials: list[tuple[float, float]], sign: float) -> float:
    """Local exponent p of value ~ stride^p from the two most recent trials, sign kept."""
    (x0, v0), (x1, v1) = trials[-2], trials[-1]
    if x0 == x1 or x0 <= 0.0 or x1 <= 0.0 or not (0.0 < v0 < math.inf and 0.0 < v1 < math.inf):
        return sign
    p = math.log(v1 / v0) / math.log(x1 / x0)
    if not math.isfinite(p) or p * sign <= 0.0:
        return sign  # noise or a non-monotone stretch: fall back on the first guess
    return math.copysign(min(max(abs(p), 0.05), 5.0), sign)


def match_stride(
    measure: Callable[[float], float],
    target: float,
    lo: float,
    hi: float,
    start: float,
    tol: float = MATCH_TOLERANCE,
    max_evals: int = 8,
    exponent: float = -1.0,
) -> StrideMatch:
    """The stride in [lo, hi] at which ``measure(stride)`` is within ``tol`` (relative) of ``target``.

    ``measure`` is monotone in the stride; ``exponent`` is the first guess of value ~ stride^p
    (-1 for a completion time, +1 for a speed). Each step solves the power law through the last
    two measurements (the first through ``exponent``), clipped to [lo, hi] and to the bracket
    found so far (bisection when the power law leaves it). Stops when matched, after
    ``max_evals`` measurements, or when the target lies beyond a bound already measured
    (``matched`` False: the stride budget cannot reach it).
    """
    if not (target > 0.0 and math.isfinite(target)):
        raise ValueError(f"target must be a finite number > 0, got {target!r}")
    if not 0.0 < lo < hi:
        raise ValueError(f"stride range must satisfy 0 < lo < hi, got [{lo}, {hi}]")
    if max_evals < 1:
        raise ValueError(f"max_evals must be >= 1, got {max_evals}")
    sign = 1.0 if exponent > 0.0 else -1.0
    trials: list[tuple[float, float]] = []
    below, above = lo, hi  # the target stride lies in [below, above]
    x = min(max(start, lo), hi)
    for _ in range(max_evals):
        v = float(measure(x))
        trials.append((x, v))
        if abs(v - target) <= tol * target:
            break
        # A larger stride moves the value in the direction of `sign`.
        if (v < target) == (sign > 0.0):
            below = x
        else:
            above = x
        if below >= above:
            break  # the target lies beyond a bound already measured
        p = sign if len(trials) < 2 else _exponent(trials, sign)
        # An infinite value (e.g. an incomplete run) has no power law through it: bisect.
        guess = x * (target / v) ** (1.0 / p) if 0.0 < v < math.inf else math.nan
        nxt = min(max(guess, below), above) if math.isfinite(guess) else 0.5 * (below + above)
        if any(abs(nxt - t[0]) <= 1e-9 for t in trials):
            nxt = 0.5 * (below + above)
            if any(abs(nxt - t[0]) <= 1e-9 for t in trials):
                break
        x = nxt
    best = min(trials, key=lambda t: abs(t[1] - target))
    return StrideMatch(
        best[0], best[1], target, abs(best[1] - target) <= tol * target, tuple(trials)
    )


def cycle_samples(gait_period_s: float, tick_s: float) -> int:
    """Samples in one gait cycle at ``tick_s`` per sample (at least 1)."""
    if not (gait_period_s > 0.0 and tick_s > 0.0):
        raise ValueError(f"gait period and tick must be > 0 s, got {gait_period_s}, {tick_s}")
    return max(1, round(gait_period_s / tick_s))


def moving_average(e: np.ndarray, window: int) -> np.ndarray:
    """Mean of each ``window`` consecutive samples of ``e`` (N,): N - window + 1 values.

    Over exactly one gait cycle this removes the gait's periodic sway (the cycle frequency and
    its harmonics) and keeps the slower error the controller is responsible for.
    """
    x = np.asarray(e, dtype=float).ravel()
    if window < 1:
        raise ValueError(f"window must be >= 1 sample, got {window}")
    if len(x) < window:
        return np.array([x.mean()]) if len(x) else np.zeros(0)
    c = np.concatenate(([0.0], np.cumsum(x)))
    return (c[window:] - c[:-window]) / window


@dataclass(frozen=True)
class CrossTrackFigures:
    """Raw and gait-cycle-averaged cross-track statistics of one run (m)."""

    rms_m: float
    max_m: float
    mean_m: float
    cycle_rms_m: float
    cycle_max_m: float

    def as_dict(self) -> dict:
        """Plain dict with eval-style key names."""
        return {
            "rms_cross_track_m": self.rms_m,
            "max_cross_track_m": self.max_m,
            "mean_cross_track_m": self.mean_m,
            "cycle_rms_cross_track_m": self.cycle_rms_m,
            "cycle_max_cross_track_m": self.cycle_max_m,
        }


def gait_averaged(cross_track: np.ndarray, window: int) -> CrossTrackFigures:
    """Figures of a per-tick cross-track series (N,) and of its one-cycle moving average."""
    e = np.asarray(cross_track, dtype=float).ravel()
    if len(e) == 0:
        raise ValueError("no cross-track samples")
    avg = moving_average(e, window)
    return CrossTrackFigures(
        float(np.sqrt(np.mean(e**2))),
        float(np.max(np.abs(e))),
        float(np.mean(e)),
        float(np.sqrt(np.mean(avg**2))),
        float(np.max(np.abs(avg))),
    )


def walking_speed(xy: np.ndarray, tick_s: float, window: int) -> float:
    """Mean forward speed (m/s) of a trajectory ``xy`` (N, 2) sampled every ``tick_s``: the
    length of its one-cycle moving average (``window`` samples, the gait's sway removed) over
    the time that average spans. On a straight walk it is the speed along the walk's line; unlike
    that, it also holds on a curved path."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(pts) < window + 1:
        raise ValueError(
            f"need more than one gait cycle of samples ({window}) for a speed, got {len(pts)}"
        )
    smooth = np.column_stack([moving_average(pts[:, k], window) for k in range(2)])
    length = float(np.sum(np.linalg.norm(np.diff(smooth, axis=0), axis=1)))
    return length / ((len(smooth) - 1) * tick_s)


@dataclass(frozen=True)
class LineSway:
    """A trajectory against its best-fit line: RMS distance (m) and speed along the line (m/s)."""

    rms_m: float
    speed_mps: float
    heading_rad: float


def sway_about_line(xy: np.ndarray, tick_s: float) -> LineSway:
    """Total-least-squares line through ``xy`` (N >= 2, 2): RMS perpendicular distance and the
    speed of the projection along it (first to last sample)."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        raise ValueError(f"need at least 2 points, got {len(pts)}")
    centre = pts.mean(axis=0)
    d = pts - centre
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    axis = vt[0]
    if axis @ (pts[-1] - pts[0]) < 0.0:
        axis = -axis
    normal = np.array((-axis[1], axis[0]))
    along = d @ axis
    duration = (len(pts) - 1) * tick_s
    return LineSway(
        float(np.sqrt(np.mean((d @ normal) ** 2))),
        float((along[-1] - along[0]) / duration) if duration > 0 else 0.0,
        float(math.atan2(axis[1], axis[0])),
    )


def phase_table(
    commands: np.ndarray,
    period_s: float,
    frequency_hz: float,
    bins: int = 10,
    skip_s: float = 0.0,
    start_s: float = 0.0,
) -> np.ndarray:
    """The mean command (bins, 3) per gait-phase bin of a run's commands (K, 3).

    Command k is held from ``start_s`` + k ``period_s`` on (controller time: the run's first step
    came ``start_s`` after the reset); its bin is the gait phase ``frequency_hz`` t (mod 1) at that
    time. Commands of the run's first ``skip_s`` (the start transient) are left out. Replayed
    open loop (:func:`offboard.fair_runs.phase_locked_walk`) the table walks the run's gait,
    modulation within each cycle included, without the feedback.
    """
    c = np.asarray(commands, dtype=float).reshape(-1, 3)
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    t = np.arange(len(c)) * period_s
    keep = t >= skip_s
    b = np.minimum((((start_s + t) * frequency_hz) % 1.0 * bins).astype(int), bins - 1)
    table = np.empty((bins, 3))
    for i in range(bins):
        rows = c[keep & (b == i)]
        if len(rows) == 0:
            raise ValueError(
                f"no command in gait-phase bin {i} of {bins} after {skip_s} s; "
                "use fewer bins or a longer run"
            )
        table[i] = rows.mean(axis=0)
    return table


@dataclass(frozen=True)
class ComparisonPoint:
    """One controller's run on one path: completion time (s) and cross-track figures (m)."""

    path: str
    controller: str
    completion_s: float
    rms_m: float
    max_m: float
    completed: bool = True


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points (time, error) no other point beats in both (lower is better)."""
    out = []
    for i, (t, e) in enumerate(points):
        dominated = any(
            (t2 <= t and e2 <= e) and (t2 < t or e2 < e)
            for j, (t2, e2) in enumerate(points)
            if j != i
        )
        if not dominated:
            out.append(i)
    return out


def figure_name(path: str) -> str:
    """File name of a path's Pareto figure: ``pareto_<path stem>.png``."""
    stem = Path(path).stem if path.lower().endswith(".csv") else path
    return f"pareto_{re.sub(r'[^A-Za-z0-9_.-]+', '-', stem)}.png"


def plot_pareto(points: Sequence[ComparisonPoint], out_dir: str | Path) -> list[Path]:
    """One figure per path in ``out_dir``: RMS and max cross-track against completion time, every
    controller a labelled point, the Pareto front of each panel drawn; the files written.

    Incomplete runs are drawn hollow and left out of the front.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in dict.fromkeys(p.path for p in points):
        rows = [p for p in points if p.path == path]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
        for ax, key, label in ((axes[0], "rms_m", "RMS"), (axes[1], "max_m", "max")):
            done = [p for p in rows if p.completed]
            front = [
                done[i] for i in pareto_front([(p.completion_s, getattr(p, key)) for p in done])
            ]
            front.sort(key=lambda p: p.completion_s)
            if front:
                ax.step(
                    [p.completion_s for p in front],
                    [100 * getattr(p, key) for p in front],
                    where="post",
                    color="0.6",
                    lw=1,
                    label="Pareto front",
                )
            for p in rows:
                y = 100 * getattr(p, key)
                face = None if p.completed else "none"
                ax.scatter([p.completion_s], [y], facecolors=face, edgecolors="k", zorder=3)
                ax.annotate(
                    p.controller,
                    (p.completion_s, y),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=8,
                )
            ax.set_xlabel("completion time (s)")
            ax.set_ylabel(f"{label} cross-track (cm)")
            ax.grid(True, alpha=0.3)
        if any(p.completed for p in rows):
            axes[0].legend(fontsize=8, loc="best")
        fig.suptitle(f"{path}: error against completion time")
        fig.tight_layout()
        f = out / figure_name(path)
        fig.savefig(f, dpi=110)
        plt.close(fig)
        written.append(f)
    return written
