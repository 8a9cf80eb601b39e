"""Joint-limit and rate clamp: pure, applied in front of every driver backend.

Targets are clamped to the joint limits, then moved at most ``max_speed * dt`` from the previous
target. A joint whose previous target is outside its limits (a robot lying on the floor at
power-on: enable holds the measured pose) may be commanded anywhere between where it is and its
limits, never further out, and never faster than the rate limit: it comes inside along whatever
the layer above asks (the onboard's soft start), at most at the rate limit, never in one step.
A target beyond
``MAX_ABS_TARGET_RAD`` (1e6 rad) is refused instead of clamped: no joint can mean it, it
is a fault upstream, and the error names the joint.

The driver's per-write path, :meth:`JointClamp.limit`, does both in one pass (one compiled call
with the ``fast`` extra); :meth:`JointClamp.check_finite` and :meth:`JointClamp.apply` are its
reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hal import clamp_kernel
from hal.errors import TargetError

#: a target of larger magnitude (rad) is refused, not clamped
MAX_ABS_TARGET_RAD = 1e6
#: ``JointClamp(kernel=...)``: "auto" (compiled when numba is installed), "compiled", "numpy"
CLAMP_KERNELS = ("auto", "compiled", "numpy")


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
        kernel: str = "auto",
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
        if kernel not in CLAMP_KERNELS:
            raise ValueError(f"clamp kernel {kernel!r} is not one of {', '.join(CLAMP_KERNELS)}")
        if kernel == "compiled" and not clamp_kernel.AVAILABLE:
            raise ValueError(
                "clamp kernel 'compiled' needs numba: pip install 'salamander-stack[fast]'"
            )
        self.compiled = kernel == "compiled" or (kernel == "auto" and clamp_kernel.AVAILABLE)
        # Per-write work buffers of the fused path (see limit()).
        self._lo = np.empty(n)
        self._hi = np.empty(n)
        self._tmp = np.empty(n)
        self._step_dt = -1.0
        self._step = np.empty(n)
        #: which joints the last :meth:`limit` changed, by rule (valid when it returned > 0)
        self.position_clamped = np.zeros(n, dtype=bool)
        self.rate_clamped = np.zeros(n, dtype=bool)
        if self.compiled:
            # Compile (or load the cached machine code) now, not inside the first write.
            clamp_kernel.load()
            self.limit(self.lower.copy(), self.lower, 1.0, np.empty(n))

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

    def limit(self, targets: np.ndarray, previous: np.ndarray, dt: float, out: np.ndarray) -> int:
        """:meth:`check_finite` then :meth:`apply` (with ``dt > 0``) fused into one pass for the
        driver's per-write path: the clamped targets go into ``out``; returns how many joints
        were changed, and when that is not zero :attr:`position_clamped` and
        :attr:`rate_clamped` say which, exactly as :meth:`apply`'s masks.

        Why one interval per joint is the same clamp: ``previous`` lies inside both the widened
        limits [min(lower, previous), max(upper, previous)] and the rate window
        [previous - step, previous + step], so clipping into one and then the other equals
        clipping into their intersection, bit for bit (min and max are exact).
        """
        arr = targets if type(targets) is np.ndarray and targets.dtype == float else None
        if arr is None or arr.shape != (len(self.names),):
            arr = self.check_finite(targets)
        if self.compiled:
            n = clamp_kernel.limit(
                arr,
                previous,
                self.lower,
                self.upper,
                self.max_speed,
                dt,
                MAX_ABS_TARGET_RAD,
                out,
                self.position_clamped,
                self.rate_clamped,
            )
            if n < 0:
                self.check_finite(arr)  # raises, naming the joints
            return n
        # One reduction admits the usual case: the sum of squares bounds every entry (a NaN or
        # an infinity fails it); check_finite names the joints of the rest.
        if not arr.dot(arr) <= MAX_ABS_TARGET_RAD**2:
            self.check_finite(arr)
        if dt != self._step_dt:
            np.multiply(self.max_speed, dt, out=self._step)
            self._step_dt = dt
        lo, hi, tmp = self._lo, self._hi, self._tmp
        np.maximum(
            np.minimum(self.lower, previous, out=lo),
            np.subtract(previous, self._step, out=tmp),
            out=lo,
        )
        np.minimum(
            np.maximum(self.upper, previous, out=hi), np.add(previous, self._step, out=tmp), out=hi
        )
        np.minimum(np.maximum(arr, lo, out=out), hi, out=out)
        if not np.not_equal(out, arr, out=self.position_clamped).any():
            return 0
        res = self.apply(arr, previous, dt)
        self.position_clamped[:] = res.position_clamped
        self.rate_clamped[:] = res.rate_clamped
        return int(np.count_nonzero(res.position_clamped | res.rate_clamped))
