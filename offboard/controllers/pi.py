"""The paper's baseline: PI on cross-track error plus a heading term, as a stride difference."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hal.rotations import wrap_angle
from offboard.controllers.base import (
    ControlInput,
    Controller,
    differential_command,
    local_projection,
)
from offboard.controllers.pure_pursuit import NOMINAL_STRIDE_M
from typedconfig import bounded
from wire.command import CommandLimits, LocomotionCommand


@dataclass(frozen=True)
class PIConfig:
    """PI on cross-track error e (m, left +) and heading error h (rad): u = -(kp e + ki ∫e dt + kh h).

    u is the turn signal as a stride difference (m, right minus left: + turns left). The default
    gains place the kinematic closed loop at a spatial natural frequency of ~4 rad/m, damping ~0.8.
    """

    kp: float = bounded(0.45, 0.0, 100.0)
    ki: float = bounded(0.01, 0.0, 100.0)
    kh: float = bounded(0.18, 0.0, 100.0)
    integral_max: float = bounded(1.0, 0.0, 1e6)  # bound of ∫e dt (m s), anti-windup
    turn_max: float = bounded(0.04, 0.0, 0.4)  # bound of |u| (m)
    base_stride: float = bounded(NOMINAL_STRIDE_M, -0.2, 0.2)
    # phi = spine_gain * u (rad/m). Off by default: which way a spine offset turns the robot, and
    # how much, is robot-specific (wire/command.py: + turns this robot right) and is
    # to be measured in simulation; a gain < 0 then adds to the stride turn.
    spine_gain: float = bounded(0.0, -100.0, 100.0)


class PIController(Controller):
    """u = -(kp e + ki ∫e dt + kh h), e cross-track (m, left +), h heading error (rad).

    u (m) is the stride difference right minus left (u > 0 turns left): left = base - u/2,
    right = base + u/2, spine phi = spine_gain * u (the sign of spine_gain sets which way the spine
    offset turns the robot; see PIConfig).
    The integral is clamped to ±integral_max and frozen while u saturates (anti-windup).
    """

    config_class = PIConfig

    def __init__(self, cfg: PIConfig | None, limits: CommandLimits) -> None:
        super().__init__(cfg if cfg is not None else PIConfig(), limits)
        self._integral = 0.0

    def reset(self) -> None:
        """Clear the integral."""
        self._integral = 0.0

    @property
    def integral(self) -> float:
        """The current ∫e dt (m s)."""
        return self._integral

    def act(self, inp: ControlInput) -> LocomotionCommand:
        """Command for the robot's cross-track and heading error against the local path tangent."""
        c = self.cfg
        proj = local_projection(inp)
        e = proj.cross_track
        h = wrap_angle(inp.pose.yaw - proj.heading) if math.isfinite(inp.pose.yaw) else 0.0
        if not math.isfinite(e):
            e = 0.0
        dt = inp.dt if math.isfinite(inp.dt) and inp.dt > 0.0 else 0.0
        u_free = -(c.kp * e + c.ki * self._integral + c.kh * h)
        saturated = abs(u_free) >= c.turn_max and (u_free * e < 0.0)
        if not saturated:
            # Integrate only while the output is free, or when integrating unwinds it.
            self._integral = min(max(self._integral + e * dt, -c.integral_max), c.integral_max)
        u = -(c.kp * e + c.ki * self._integral + c.kh * h)
        u = min(max(u, -c.turn_max), c.turn_max)
        return differential_command(c.base_stride, u, c.spine_gain * u, self.limits)
