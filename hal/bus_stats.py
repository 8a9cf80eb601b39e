"""Per-bus counters and a reply-latency window, kept by the bus drivers (pure, no I/O)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from hal.types import BusStats

LATENCY_WINDOW = 2000  # replies kept for the percentiles


@dataclass
class BusCounters:
    """Mutable counters of one bus; :meth:`snapshot` gives the immutable :class:`BusStats`."""

    bus: str
    tx: int = 0
    rx: int = 0
    timeouts: int = 0
    stray: int = 0
    error_frames: int = 0
    bus_off: int = 0
    error_passive: int = 0
    warnings: int = 0
    last_error: str = ""
    latencies: deque[float] = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))

    def reply(self, latency_s: float) -> None:
        """Count one accepted reply that took ``latency_s`` since its request."""
        self.rx += 1
        self.latencies.append(latency_s)

    def snapshot(self) -> BusStats:
        """The counters as they are now, with latency p50/p99 over the window."""
        p50 = p99 = None
        if self.latencies:
            arr = np.fromiter(self.latencies, float, len(self.latencies))
            p50, p99 = (float(v) for v in np.percentile(arr, (50.0, 99.0)))
        return BusStats(
            bus=self.bus,
            tx=self.tx,
            rx=self.rx,
            timeouts=self.timeouts,
            stray=self.stray,
            error_frames=self.error_frames,
            bus_off=self.bus_off,
            error_passive=self.error_passive,
            warnings=self.warnings,
            latency_p50_s=p50,
            latency_p99_s=p99,
            last_error=self.last_error,
        )
