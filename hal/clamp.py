"""Joint-limit and rate clamp: pure, applied in front of every driver backend.

Targets are clamped to the joint limits, then moved at most ``max_speed * dt`` from the previous
target. A joint whose previous target is outside its limits (a robot lying on the floor at
power-on: enable holds the measured pose) may be commanded anywhere between where it is and its
limits, never further out, and never faster than the rate limit: it comes inside along whatever
the layer above asks (the onboard's soft start), at most at the rate limit, never in one step.
A target beyond
``MAX_ABS_TARGET_RAD`` (1e6 rad) is refused instead of clamped: no joint can mean it, it
is a fault upstream, and the error names the joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hal.errors import TargetError

#: a target of larger magnitude (rad) is refused, not clamped
MAX_ABS_TARGET_RAD = 1e6


@dataclass(frozen=True)
class ClampResult:
    """Clamped targets and masks of which joints were changed by each rule."""

    targets: np.ndarray
    position_clamped: np.ndarray
    rate_clamped: np.ndarray


class JointClamp:
    """Holds targets inside [lower, upper] and moves each by at most ``max_speed * dt`` per write."""

    def __init__(
        self,
        names: tuple[str, ...],
        lower: np.ndarray,
        upper: np.ndarray,
        max_speed: np.ndarray,
    ) -> None:
        self.names = tuple(names)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.max_speed = np.asarray(max_speed, dtype=float)
        n = len(self.names)
        if not (self.lower.shape == self.upper.shape == self.max_speed.shape == (n,)):
            raise ValueError("clamp limits must have one entry per joint")
        if np.any(self.lower > self.upper):
            bad = self.names[int(np.argmax(self.lower > self.upper))]
            raise ValueError(f"joint {bad!r}: lower limit above upper limit")

    def check_finite(self, targets: np.ndarray) -> np.ndarray:
        """Return ``targets`` as a float array, refusing a wrong shape or a non-finite value."""
        arr = np.asarray(targets, dtype=float)
        if arr.shape != (len(self.names),):
            raise TargetError(
                f"expected {len(self.names)} joint targets in robot.yaml order, got shape {arr.shape}"
            )
        # One reduction admits the usual case (a NaN makes the maximum NaN, which fails it); the
        # checks below name the joints of the rest.
        if np.abs(arr).max() <= MAX_ABS_TARGET_RAD:
            return arr
        finite = np.isfinite(arr)
        if not finite.all():
            names = [self.names[i] for i in np.flatnonzero(~finite)]
            raise TargetError(f"non-finite target for joint(s) {', '.join(names)}; nothing sent")
        far = np.abs(arr) > MAX_ABS_TARGET_RAD
        if far.any():
            bad = ", ".join(
                f"{self.names[i]} = {arr[i]:.6g} rad (limits [{self.lower[i]:g}, {self.upper[i]:g}])"
                for i in np.flatnonzero(far)
            )
            raise TargetError(
                f"target beyond ±{MAX_ABS_TARGET_RAD:g} rad for joint(s) "
                f"{bad}; nothing sent (check the controller that produced it)"
            )
        return arr

    def apply(self, targets: np.ndarray, previous: np.ndarray | None, dt: float) -> ClampResult:
        """Clamp finite ``targets`` to the limits, then to the rate limit from ``previous``.

        The limits are widened to include ``previous``, so a joint outside them is never pulled
        in faster than asked, and never let further out.
        """
        if previous is None or dt <= 0.0:
            lim = np.minimum(np.maximum(targets, self.lower), self.upper)
            return ClampResult(lim, lim != targets, np.zeros(len(self.names), dtype=bool))
        lim = np.minimum(
            np.maximum(targets, np.minimum(self.lower, previous)), np.maximum(self.upper, previous)
        )
        pos_mask = lim != targets
        step = self.max_speed * dt
        out = np.minimum(np.maximum(lim, previous - step), previous + step)
        rate_mask = out != lim
        return ClampResult(out, pos_mask, rate_mask)
