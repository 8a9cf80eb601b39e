"""The one interface of the high-level controllers (PI, pure pursuit, learned policies)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from offboard.geometry import Pose2D
from offboard.paths import Path2D
from wire.command import CommandLimits, LocomotionCommand


@dataclass(frozen=True)
class ControlInput:
    """Everything a controller may use at one high-level step (time ``t`` and ``dt`` in s)."""

    t: float
    pose: Pose2D
    window_robot: np.ndarray  # (n, 2), robot frame (eq. 2-3)
    observation: np.ndarray  # the ObservationBuilder output, float32
    path: Path2D
    path_index: int  # the window's first point
    dt: float


class Controller(ABC):
    """Maps a :class:`ControlInput` to a command that is finite and inside ``limits``."""

    #: The config dataclass the registry builds this controller from (None: takes no config).
    config_class: ClassVar[type | None] = None

    def __init__(self, cfg: Any, limits: CommandLimits) -> None:
        self.cfg = cfg
        self.limits = limits

    @property
    def observation_integral(self) -> bool | None:
        """The observation this controller was built for: True with the integral terms (eq. 4-5),
        False without them, None when it reads no observation (the planner config decides)."""
        return None

    @property
    def observation_version(self) -> int | None:
        """The observation version (docs/observation.md) this controller was built for; None when
        it reads no observation (the planner config decides)."""
        return None

    def reset(self) -> None:  # noqa: B027 - stateless controllers need nothing
        """Forget internal state (integrators, filters) before a new run."""

    @abstractmethod
    def act(self, inp: ControlInput) -> LocomotionCommand:
        """The command (l_left, l_right, phi) for this step, inside ``limits``."""


def local_projection(inp: ControlInput):  # -> paths.Projection
    """The robot's projection onto the path segments around the window's first point."""
    return inp.path.project_near((inp.pose.x, inp.pose.y), inp.path_index)


def differential_command(
    base: float, turn: float, spine: float, limits: CommandLimits
) -> LocomotionCommand:
    """Strides ``base -/+ turn/2`` (left/right; turn > 0 turns left) and spine, inside ``limits``.

    When one stride would leave its range both are shifted together, so the stride difference (the
    turn) is kept where the range allows it.
    """
    if not (math.isfinite(base) and math.isfinite(turn) and math.isfinite(spine)):
        base = base if math.isfinite(base) else 0.0
        turn = turn if math.isfinite(turn) else 0.0
        spine = spine if math.isfinite(spine) else 0.0
    left, right = fit_turn(base, turn, limits.stride_min, limits.stride_max)
    sm = limits.spine_max
    return LocomotionCommand(left, right, min(max(spine, -sm), sm))


def fit_turn(base: float, turn: float, lo: float, hi: float) -> tuple[float, float]:
    """Strides ``base -/+ turn/2`` inside [lo, hi], both shifted together when one would leave
    the range (the turn is kept where the range allows it)."""
    span = hi - lo
    turn = min(max(turn, -span), span)
    left = base - 0.5 * turn
    right = base + 0.5 * turn
    high = max(left, right) - hi
    if high > 0.0:
        left -= high
        right -= high
    low = lo - min(left, right)
    if low > 0.0:
        left += low
        right += low
    # One final clip in floats (cheaper than limits.clip): the result is inside the range
    # whatever rounding the shifts above left.
    return min(max(left, lo), hi), min(max(right, lo), hi)
