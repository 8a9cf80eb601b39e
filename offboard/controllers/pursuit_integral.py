"""Pure pursuit with integral action: the look-ahead arc plus a designed integral of the error.

Pure pursuit alone leaves a steady offset wherever something biases the turn: on a circle its
chord cuts inside, and a learned correction added to it (offboard/controllers/residual.py) can
carry a bias of its own. The integral of the signed cross-track error over the distance walked
along the path removes both, with a gain chosen for the kinematic loop rather than learned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from offboard.controllers.base import ControlInput
from offboard.controllers.pure_pursuit import PurePursuitConfig, PurePursuitController
from offboard.paths import Path2D, Projection
from typedconfig import bounded
from wire.command import CommandLimits

# Progress along the path per control period above this (m) is a jump of the projection (a
# shortcut, a pose glitch), not walking: the robot covers about 0.01 m a period.
STEP_MAX_M = 0.05


@dataclass(frozen=True)
class PursuitIntegralConfig(PurePursuitConfig):
    """Pure pursuit (see PurePursuitConfig) plus κ_I = -integral_gain ∫ e ds.

    e is the cross-track error (m, left +) and s the arc length walked along the path (m), so
    the gain is per m³ and the integral's effect does not depend on the speed. Linearised on a
    straight path (look-ahead L) the error obeys e''' + (2/L) e'' + (2/L²) e' + integral_gain e = 0
    in s; the default 20 /m³ with L = 0.3 m keeps the fast pair's damping at 0.7 and settles the
    integral over ~0.8 m. Anti-windup: the sum is bounded by integral_curvature_max, and taken
    only while |e| <= integral_band (far off, the look-ahead already steers back) and while the
    path's curvature is steady: over one look-ahead ahead of the robot and one behind it, it
    differs by at most steady_curvature_change. Where the curvature changes, pure pursuit's error
    follows the path's shape and reverses with it; summing it would carry one bend's error into
    the next.

    Where the curvature changes, what an integral can still remove is a turn that falls short
    (or overshoots) in proportion to the path's curvature κ_p, which shows as e ∝ -κ_p on every
    bend. ``adaptation_gain`` (1/m) sums the error weighted by the curvature into a turning gain
    g = -adaptation_gain ∫ e κ_p ds (bounded by ±adaptation_max) and adds g κ_p to the command:
    its steady state is zero on a path followed exactly, it does not move on a straight line
    (κ_p = 0), and it is kept across bends, so a sine's error is not carried from one bend into
    the next with the wrong sign. The default 30 /m adapts g over about a metre of bends; 0
    disables it.
    """

    integral_gain: float = bounded(20.0, 0.0, 1000.0)  # 1/m³
    integral_band: float = bounded(0.1, 0.0, 10.0)  # m
    integral_curvature_max: float = bounded(1.0, 0.0, 100.0)  # 1/m
    steady_curvature_change: float = bounded(0.3, 0.0, 100.0)  # 1/m
    adaptation_gain: float = bounded(30.0, 0.0, 1000.0)  # 1/m
    adaptation_max: float = bounded(0.5, 0.0, 10.0)  # bound of the turning gain g

    #: Settings added after policy files first recorded this config, with the value the
    #: releases before them ran: a file that does not record one was trained without it.
    settings_before_they_existed: ClassVar[dict[str, float]] = {"adaptation_gain": 0.0}


def menger_curvature(
    p: tuple[float, float], q: tuple[float, float], r: tuple[float, float]
) -> float:
    """The curvature (1/m, + turning left from p to r) of the circle through three points."""
    ax, ay = q[0] - p[0], q[1] - p[1]
    bx, by = r[0] - q[0], r[1] - q[1]
    cx, cy = r[0] - p[0], r[1] - p[1]
    sides = math.hypot(ax, ay) * math.hypot(bx, by) * math.hypot(cx, cy)
    return 2.0 * (ax * cy - ay * cx) / sides if sides > 0.0 else 0.0


def chord_curvature(path: Path2D, s: float, length: float) -> tuple[float, float]:
    """The path's curvature (1/m, + left) over ``length`` behind and ahead of arc length ``s``:
    of the circles through the path's points at s - length, s - length/2, s and at s,
    s + length/2, s + length."""
    here = path.point_xy(s)
    behind = menger_curvature(path.point_xy(s - length), path.point_xy(s - 0.5 * length), here)
    ahead = menger_curvature(here, path.point_xy(s + 0.5 * length), path.point_xy(s + length))
    return behind, ahead


class PursuitIntegralController(PurePursuitController):
    """Pure pursuit's curvature plus -integral_gain ∫ e ds (see PursuitIntegralConfig)."""

    config_class = PursuitIntegralConfig

    def __init__(self, cfg: PursuitIntegralConfig | None, limits: CommandLimits) -> None:
        super().__init__(cfg if cfg is not None else PursuitIntegralConfig(), limits)
        self.reset()

    def reset(self) -> None:
        """Clear the integral and the turning gain."""
        self._integral = 0.0  # ∫ e ds (m²)
        self._gain = 0.0  # g = -adaptation_gain ∫ e κ_p ds
        self._ahead = 0.0  # the path's curvature over one look-ahead ahead (1/m)
        self._s: float | None = None  # the arc length of the last step's projection

    @property
    def turning_gain(self) -> float:
        """The current adapted turning gain g (the command adds g κ_p)."""
        return self._gain

    @property
    def integral(self) -> float:
        """The current ∫ e ds (m²)."""
        return self._integral

    def integral_curvature(self, path: Path2D, proj: Projection) -> float:
        """Update the integral and the turning gain with this step's error and progress along
        ``path`` (``proj``: the robot's projection onto it); their curvature (1/m, + turns
        left): the integral's plus g times the path's curvature one look-ahead ahead."""
        c = self.cfg
        e, s = proj.cross_track, proj.s
        if math.isfinite(e) and math.isfinite(s):
            ds = s - self._s if self._s is not None else 0.0
            behind, ahead = chord_curvature(path, s, c.lookahead)
            self._ahead = ahead
            if 0.0 < ds <= STEP_MAX_M and abs(e) <= c.integral_band:
                if abs(ahead - behind) <= c.steady_curvature_change:
                    bound = c.integral_curvature_max / c.integral_gain if c.integral_gain else 0.0
                    self._integral = min(max(self._integral + e * ds, -bound), bound)
                kappa_p = 0.5 * (behind + ahead)
                g = self._gain - c.adaptation_gain * e * kappa_p * ds
                self._gain = min(max(g, -c.adaptation_max), c.adaptation_max)
            self._s = s
        return -c.integral_gain * self._integral + self._gain * self._ahead

    def steering(self, inp: ControlInput, proj: Projection) -> float:
        """Pure pursuit's curvature plus the integral's, clipped to ±curvature_max."""
        c = self.cfg
        kappa = self.curvature(inp, proj) + self.integral_curvature(inp.path, proj)
        return min(max(kappa, -c.curvature_max), c.curvature_max)
