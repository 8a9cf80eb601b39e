"""Path-following metrics of a run (pure): cross-track error statistics over the trajectory."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from offboard.paths import Path2D


@dataclass(frozen=True)
class TrackingMetrics:
    """The figures `salamander eval` and `salamander demo` print."""

    completed: bool
    rms_cross_track_m: float
    max_cross_track_m: float
    mean_cross_track_m: float  # signed, left of the path positive: the steady-state error
    duration_s: float
    path_length_m: float
    reason: str

    def as_dict(self) -> dict:
        """Plain dict for JSON output."""
        return asdict(self)


def tracking_metrics(
    path: Path2D, xy: np.ndarray, duration_s: float, completed: bool, reason: str
) -> TrackingMetrics:
    """Cross-track error (distance of the trunk centre to the path polyline) over ``xy`` (N, 2)."""
    e = path.cross_track_many(np.asarray(xy, float)) if len(xy) else np.zeros(1)
    return TrackingMetrics(
        completed=bool(completed),
        rms_cross_track_m=float(np.sqrt(np.mean(e**2))),
        max_cross_track_m=float(np.max(np.abs(e))),
        mean_cross_track_m=float(np.mean(e)),
        duration_s=float(duration_s),
        path_length_m=float(path.length),
        reason=reason,
    )
