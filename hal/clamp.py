"""Joint-limit and rate clamp: pure, applied in front of every driver backend."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.errors import TargetError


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
        # One dot product is finite iff every entry is (cheap); only then find the culprits.
        if not math.isfinite(float(arr @ arr)):
            names = [self.names[i] for i in np.flatnonzero(~np.isfinite(arr))]
            raise TargetError(f"non-finite target for joint(s) {', '.join(names)}; nothing sent")
        return arr

    def apply(self, targets: np.ndarray, previous: np.ndarray | None, dt: float) -> ClampResult:
        """Clamp finite ``targets`` to the limits, then to the rate limit from ``previous``."""
        lim = np.minimum(np.maximum(targets, self.lower), self.upper)
        pos_mask = lim != targets
        if previous is None or dt <= 0.0:
            return ClampResult(lim, pos_mask, np.zeros_like(pos_mask))
        step = self.max_speed * dt
        # previous is inside the limits, so clamping toward it cannot leave them.
        out = np.minimum(np.maximum(lim, previous - step), previous + step)
        rate_mask = out != lim
        return ClampResult(out, pos_mask, rate_mask)
