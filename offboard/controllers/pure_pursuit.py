"""Pure pursuit: steer on the arc through a look-ahead point on the path."""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.controllers.base import (
    ControlInput,
    Controller,
    differential_command,
    local_projection,
)
from offboard.paths import Projection
from typedconfig import bounded
from wire.command import CommandLimits, LocomotionCommand

# Effective track width of the feet (m) and nominal stride (m): the differential-drive model that
# turns a path curvature into a stride difference when the robot has no turning calibration (see
# PurePursuitConfig.stride_per_curvature).
TRACK_WIDTH_M = 0.47
NOMINAL_STRIDE_M = 0.06
DIFFERENTIAL_DRIVE_STRIDE_PER_CURVATURE = TRACK_WIDTH_M * NOMINAL_STRIDE_M  # m per 1/m


@dataclass(frozen=True)
class PurePursuitConfig:
    """Pure pursuit: look-ahead ``lookahead`` (m) along the path; κ = 2 y_L / L²; gains per curvature.

    ``stride_per_curvature`` (m per 1/m): the stride difference (right - left) that turns the
    robot at a curvature of 1/m. Unset, the offboard config's loader takes it from the robot's
    turning calibration (-1 / turning.model.per_stride_difference, offboard/config.py
    :func:`with_turning_calibration`). Without one, the differential-drive approximation: strides
    l_l, l_r at step rate f give v = f (l_l + l_r)/2 and ω = f (l_r - l_l)/W, so κ = Δl / (W l)
    with l the mean stride: Δl = κ W l = 0.47 * 0.06 m². The salamander's feet slip and its
    spine swings, so it turns at about 0.55 of that model (calibration/robots/salamander.yaml).
    """

    lookahead: float = bounded(0.3, 0.01, 10.0)
    stride_per_curvature: float | None = bounded(None, 0.0, 1.0)  # m per 1/m
    spine_per_curvature: float = bounded(0.0, -10.0, 10.0)  # rad per 1/m; off: see PIConfig
    curvature_max: float = bounded(4.0, 0.0, 100.0)  # 1/m
    base_stride: float = bounded(NOMINAL_STRIDE_M, -0.2, 0.2)
    # base stride / (1 + slowdown |κ|): shorter strides on sharp curves; 0 disables it.
    slowdown: float = bounded(0.0, 0.0, 100.0)


class PurePursuitController(Controller):
    """Look-ahead point at arc length s_proj + L_d; κ = 2 y_L / (x_L² + y_L²) in the robot frame.

    Stride difference (right minus left) = stride_per_curvature κ, spine = spine_per_curvature κ,
    base stride / (1 + slowdown |κ|). A look-ahead point behind the robot gives the largest
    curvature towards its side.
    """

    config_class = PurePursuitConfig

    def __init__(self, cfg: PurePursuitConfig | None, limits: CommandLimits) -> None:
        super().__init__(cfg if cfg is not None else PurePursuitConfig(), limits)
        gain = self.cfg.stride_per_curvature
        self.stride_per_curvature = (
            gain if gain is not None else DIFFERENTIAL_DRIVE_STRIDE_PER_CURVATURE
        )

    def curvature(self, inp: ControlInput, proj: Projection | None = None) -> float:
        """The commanded curvature (1/m, + turns left), clipped to ±curvature_max; ``proj``: the
        robot's projection onto the path when the caller has it."""
        c = self.cfg
        if proj is None:
            proj = local_projection(inp)
        tx, ty = inp.path.point_xy(proj.s + c.lookahead)
        pose = inp.pose
        dx, dy = tx - pose.x, ty - pose.y
        cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
        xl = cy * dx + sy * dy  # the look-ahead point in the robot frame
        yl = cy * dy - sy * dx
        d2 = xl * xl + yl * yl
        if not math.isfinite(d2):
            return 0.0
        if xl <= 0.0:
            kappa = math.copysign(c.curvature_max, yl) if yl != 0.0 else c.curvature_max
        elif d2 < 1e-12:
            kappa = 0.0
        else:
            kappa = 2.0 * yl / d2
        return min(max(kappa, -c.curvature_max), c.curvature_max)

    def steering(self, inp: ControlInput, proj: Projection) -> float:
        """The curvature the command steers (1/m, + turns left); ``proj``: the robot's projection
        onto the path. Pure pursuit's is :meth:`curvature`."""
        return self.curvature(inp, proj)

    def act(self, inp: ControlInput) -> LocomotionCommand:
        """Command steering towards the look-ahead point."""
        c = self.cfg
        kappa = self.steering(inp, local_projection(inp))
        base = c.base_stride / (1.0 + c.slowdown * abs(kappa))
        return differential_command(
            base, self.stride_per_curvature * kappa, c.spine_per_curvature * kappa, self.limits
        )
