"""Per-bus counters and a reply-latency window, kept by the bus drivers (pure, no I/O)."""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np

from hal.types import BusStats

LATENCY_WINDOW = 2000  # replies kept for the percentiles

#: the integer counters of BusStats, counted by BusCounters
COUNTS = tuple(f.name for f in dataclasses.fields(BusStats) if f.type == "int")


class BusCounters:
    """Mutable counters of one bus (the int fields of :class:`BusStats`, plus ``last_error``).

    :meth:`snapshot` gives the immutable :class:`BusStats`, with latency p50/p99 over the window.
    """

    def __init__(self, bus: str) -> None:
        self.bus = bus
        for name in COUNTS:
            setattr(self, name, 0)
        self.last_error = ""
        self.latencies: deque[float] = deque(maxlen=LATENCY_WINDOW)

    def reply(self, latency_s: float) -> None:
        """Count one accepted reply that took ``latency_s`` since its request."""
        self.rx += 1
        self.latencies.append(latency_s)

    def snapshot(self) -> BusStats:
        """The counters as they are now."""
        p50 = p99 = None
        if self.latencies:
            arr = np.fromiter(self.latencies, float, len(self.latencies))
            p50, p99 = (float(v) for v in np.percentile(arr, (50.0, 99.0)))
        return BusStats(
            bus=self.bus,
            latency_p50_s=p50,
            latency_p99_s=p99,
            last_error=self.last_error,
            **{name: getattr(self, name) for name in COUNTS},
        )
