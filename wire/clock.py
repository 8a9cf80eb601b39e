"""Loop clocks injected into the onboard service: real time (absolute deadlines) and lockstep.

Both count loop time in seconds from ``start()``; tick ``k`` is due at ``k * period``. Messages
are stamped with the wall clock (``wall_ns``), which the protocol's age checks use in both modes.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Protocol


class LoopClock(Protocol):
    """What the onboard service needs from a clock."""

    period: float
    overruns: int

    def start(self) -> None:
        """Make loop time 0 now; the first tick is due immediately."""

    def now(self) -> float:
        """Loop time (s) since ``start()``."""

    def tick(self) -> float:
        """Wait for the next tick's deadline and return the loop time at which it runs."""

    def wall_ns(self) -> int:
        """Wall-clock time (ns since the Unix epoch), the clock message stamps use."""

    def interrupt(self) -> None:
        """Wake a waiting ``tick()`` early (used by ``stop()``)."""


class RealClock:
    """Ticks at absolute deadlines ``start + k * period`` on ``time.perf_counter`` (no drift).

    A tick that is asked for after its deadline counts one overrun (the loop body before it took
    longer than the time left). When the loop falls more than
    ``max_lag_periods`` behind, the missed deadlines are skipped (counted in ``skipped``) instead
    of running a burst of late ticks back to back.
    """

    def __init__(self, period: float, max_lag_periods: int = 4) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"clock period must be a positive number of seconds, got {period!r}")
        if max_lag_periods < 1:
            raise ValueError(f"max_lag_periods must be >= 1, got {max_lag_periods}")
        self.period = float(period)
        self.max_lag_periods = max_lag_periods
        self.overruns = 0
        self.skipped = 0
        self._t0 = time.perf_counter()
        self._k = 0
        self._wake = threading.Event()

    def start(self) -> None:
        """Loop time 0 is now; tick 0 is due now."""
        self._t0 = time.perf_counter()
        self._k = 0
        self.overruns = 0
        self.skipped = 0

    def now(self) -> float:
        """Loop time (s) since ``start()``."""
        return time.perf_counter() - self._t0

    def sleep_until(self, deadline: float) -> None:
        """Sleep until loop time ``deadline`` (absolute), or until ``interrupt()``."""
        while not self._wake.is_set():
            delay = deadline - self.now()
            if delay <= 0.0:
                return
            # Event.wait sleeps in the kernel; waking a little early and re-checking keeps the
            # deadline without spinning.
            self._wake.wait(delay)

    def tick(self) -> float:
        """Wait for deadline ``k * period`` and return the loop time now."""
        deadline = self._k * self.period
        now = self.now()
        if now > deadline:
            # The previous loop body ran past this tick's deadline.
            self.overruns += 1
            if now - deadline > self.max_lag_periods * self.period:
                k_next = math.ceil(now / self.period)
                self.skipped += k_next - self._k
                self._k = k_next
                deadline = self._k * self.period
        self.sleep_until(deadline)
        self._k += 1
        return self.now()

    def wall_ns(self) -> int:
        """``time.time_ns()``."""
        return time.time_ns()

    def interrupt(self) -> None:
        """Wake ``sleep_until`` now and make later sleeps return at once."""
        self._wake.set()


class LockstepClock:
    """Advances exactly one period per ``tick()`` and never sleeps (tests, simulation)."""

    def __init__(self, period: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"clock period must be a positive number of seconds, got {period!r}")
        self.period = float(period)
        self.overruns = 0
        self._k = 0
        self._t = 0.0

    def start(self) -> None:
        """Loop time 0; tick 0 is next."""
        self._k = 0
        self._t = 0.0

    def now(self) -> float:
        """Loop time of the last tick (0 before the first)."""
        return self._t

    def tick(self) -> float:
        """Loop time ``k * period`` of the next tick, without waiting."""
        self._t = self._k * self.period
        self._k += 1
        return self._t

    def wall_ns(self) -> int:
        """``time.time_ns()``: messages come from real processes, stamped with the wall clock."""
        return time.time_ns()

    def interrupt(self) -> None:
        """Nothing to wake: lockstep never waits."""
