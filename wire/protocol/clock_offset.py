"""Clock offset estimation between hosts that do not share a clock (pure: times are arguments).

Two estimators, both on nanosecond wall-clock stamps:

* :class:`OffsetFilter` — the NTP four-timestamp exchange carried by Heartbeat messages: ``t1``
  local send, ``t2`` peer receive, ``t3`` peer send, ``t4`` local receive. One exchange gives
  ``offset = ((t2 - t1) + (t3 - t4)) / 2`` (peer clock minus local clock) and
  ``delay = (t4 - t1) - (t3 - t2)``; the true offset lies within ``offset ± delay / 2``. The filter
  keeps the last ``window`` exchanges and takes the one with the smallest delay.
* :class:`ArrivalOffset` — one-way streams (a mocap server's stamps): the smallest
  ``receive - stamp`` over the last ``window`` samples, which is the clock offset plus the
  fastest transport delay.

A new sample that disagrees with the current estimate by more than ``max_jump_s`` (beyond both
samples' own uncertainty) is a clock jump: it is reported (:attr:`OffsetFilter.jumps`, and the
returned :class:`Update`), the previous estimate is kept, and only after ``window`` such samples
in a row does the filter adopt the new clock. ``docs/protocol.md`` ("Clocks") is the reference.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

from typedconfig.fields import bounded
from wire.protocol.messages import Echo


@dataclass(frozen=True)
class ClockSyncConfig:
    """Exchanges kept (the minimum-delay one wins), jump bound (s), slowest usable round trip (s)."""

    window: int = bounded(8, 1, 1024)
    max_jump_s: float = bounded(0.05, 0.0001, 3600.0)
    max_rtt_s: float = bounded(0.5, 0.0001, 60.0)
    max_peers: int = bounded(64, 1, 4096)


@dataclass(frozen=True)
class OffsetEstimate:
    """Peer clock minus local clock (ns), its half-width uncertainty (ns), the round trip (ns)."""

    offset_ns: int
    uncertainty_ns: int
    rtt_ns: int
    samples: int
    jumps: int = 0

    def to_local_ns(self, peer_stamp_ns: int) -> int:
        """A peer stamp expressed on the local clock."""
        return peer_stamp_ns - self.offset_ns


@dataclass(frozen=True)
class Update:
    """What one sample did: ``jump`` is the reported disagreement (ns) when it was one."""

    estimate: OffsetEstimate | None
    jump_ns: int | None = None
    resynced: bool = False


@dataclass(frozen=True)
class _Sample:
    offset_ns: int
    delay_ns: int


def exchange(t1: int, t2: int, t3: int, t4: int) -> tuple[int, int]:
    """(offset, delay) in ns of one four-timestamp exchange (NTP's formulas, integer ns)."""
    offset = ((t2 - t1) + (t3 - t4)) // 2
    delay = (t4 - t1) - (t3 - t2)
    return offset, delay


class _MinWindow:
    """The last ``window`` samples, a jump detector, and the minimum-delay sample as estimate."""

    def __init__(self, cfg: ClockSyncConfig) -> None:
        self.cfg = cfg
        self._window: deque[_Sample] = deque(maxlen=cfg.window)
        self._outliers: deque[_Sample] = deque(maxlen=cfg.window)
        self._best: _Sample | None = None
        self.jumps = 0
        self.samples = 0

    def estimate(self) -> OffsetEstimate | None:
        best = self._best
        if best is None:
            return None
        return OffsetEstimate(
            best.offset_ns, max(best.delay_ns, 0) // 2, best.delay_ns, self.samples, self.jumps
        )

    def add(self, s: _Sample) -> Update:
        best = self._best
        jump = None if best is None else self._disagreement(best, s)
        if jump is None:
            self._outliers.clear()
            self._window.append(s)
            self._best = min(self._window, key=lambda w: w.delay_ns)
            self.samples += 1
            return Update(self.estimate())
        if not self._outliers:
            self.jumps += 1  # one report per jump, however many samples confirm it
        self._outliers.append(s)
        if len(self._outliers) < self.cfg.window:
            return Update(self.estimate(), jump_ns=jump)
        # The new clock held for a whole window: adopt it (the jump was reported when it began).
        self._window = deque(self._outliers, maxlen=self.cfg.window)
        self._outliers.clear()
        self._best = min(self._window, key=lambda w: w.delay_ns)
        self.samples += 1
        return Update(self.estimate(), jump_ns=jump, resynced=True)

    def _disagreement(self, best: _Sample, s: _Sample) -> int | None:
        diff = s.offset_ns - best.offset_ns
        slack = (max(best.delay_ns, 0) + max(s.delay_ns, 0)) // 2
        if abs(diff) > self.cfg.max_jump_s * 1e9 + slack:
            return diff
        return None


class OffsetFilter:
    """Minimum-delay offset filter over the last ``window`` heartbeat exchanges with one peer."""

    def __init__(self, cfg: ClockSyncConfig | None = None) -> None:
        self.cfg = cfg or ClockSyncConfig()
        self._min = _MinWindow(self.cfg)
        self.discarded = 0  # exchanges slower than max_rtt_s or with a negative delay

    @property
    def jumps(self) -> int:
        """Clock jumps reported so far."""
        return self._min.jumps

    def estimate(self) -> OffsetEstimate | None:
        """The current estimate (None before the first usable exchange)."""
        return self._min.estimate()

    def add(self, t1: int, t2: int, t3: int, t4: int) -> Update:
        """Feed one exchange (ns stamps: t1, t4 local clock; t2, t3 peer clock)."""
        offset, delay = exchange(t1, t2, t3, t4)
        if delay < 0 or delay > self.cfg.max_rtt_s * 1e9:
            # Negative delay: the peer's turnaround exceeds the round trip, i.e. a stamp is bad.
            self.discarded += 1
            return Update(self.estimate())
        return self._min.add(_Sample(offset, delay))


class ArrivalOffset:
    """One-way stream: ``min(receive - stamp)`` over the last ``window`` samples (ns).

    The estimate folds the sender clock's offset together with the fastest delivery, so a
    sample's age, ``receive - stamp - estimate``, is its delay beyond the fastest one seen. A
    change of that minimum by more than ``max_jump_s`` is counted as a jump (and reported by
    :meth:`add`); the new minimum is used from then on, as every sample in the window agrees.
    """

    def __init__(self, cfg: ClockSyncConfig | None = None) -> None:
        self.cfg = cfg or ClockSyncConfig()
        self._window: deque[int] = deque(maxlen=self.cfg.window)
        self._min: int | None = None
        self.jumps = 0

    def estimate_ns(self) -> int | None:
        """The current ``min(receive - stamp)`` (ns), or None before any sample."""
        return self._min

    def estimate(self) -> OffsetEstimate | None:
        """The sender's clock minus this one with the fastest delay folded in (no uncertainty)."""
        if self._min is None:
            return None
        return OffsetEstimate(-self._min, 0, 0, len(self._window), self.jumps)

    def add(self, stamp_ns: int, receive_ns: int) -> int | None:
        """Feed one sample; returns the jump (ns) when the minimum moved beyond the bound."""
        self._window.append(receive_ns - stamp_ns)
        new = min(self._window)
        old, self._min = self._min, new
        if old is not None and abs(new - old) > self.cfg.max_jump_s * 1e9:
            self.jumps += 1
            return new - old
        return None

    def age_ns(self, stamp_ns: int, receive_ns: int) -> int | None:
        """Delay of a sample beyond the fastest one in the window (None before any sample)."""
        return None if self._min is None else receive_ns - stamp_ns - self._min


class PeerClocks:
    """Clock estimates for every peer heard on the heartbeat exchange (least recent forgotten).

    ``heard(session, stamp, rx)`` records a peer heartbeat (to echo back); ``echoes()`` is what
    the next local heartbeat carries; ``exchange(...)`` feeds the peer's echo of a local
    heartbeat. Not thread-safe: the caller serialises access.
    """

    def __init__(self, cfg: ClockSyncConfig | None = None, max_echoes: int = 16) -> None:
        self.cfg = cfg or ClockSyncConfig()
        self.max_echoes = max_echoes
        self._filters: OrderedDict[int, OffsetFilter] = OrderedDict()
        self._heard: OrderedDict[int, Echo] = OrderedDict()

    def heard(self, session: int, stamp_ns: int, receive_ns: int) -> None:
        """A heartbeat of ``session`` stamped ``stamp_ns`` arrived at local ``receive_ns``."""
        self._heard.pop(session, None)
        self._heard[session] = Echo(session, stamp_ns, receive_ns)
        while len(self._heard) > self.max_echoes:
            self._heard.popitem(last=False)

    def echoes(self) -> tuple[Echo, ...]:
        """Echoes for the next local heartbeat, most recently heard peer last."""
        return tuple(self._heard.values())

    def exchange(self, session: int, t1: int, t2: int, t3: int, t4: int) -> Update:
        """Feed ``session``'s echo of a local heartbeat (t1 local send, t2 its receive, t3 its
        send, t4 local receive)."""
        f = self._filters.pop(session, None) or OffsetFilter(self.cfg)
        self._filters[session] = f
        while len(self._filters) > self.cfg.max_peers:
            self._filters.popitem(last=False)
        return f.add(t1, t2, t3, t4)

    def estimate(self, session: int) -> OffsetEstimate | None:
        """The estimate for ``session`` (None before its first exchange)."""
        f = self._filters.get(session)
        return None if f is None else f.estimate()

    def estimates(self) -> dict[int, OffsetEstimate]:
        """Every peer with an estimate, by session."""
        out = {}
        for s, f in self._filters.items():
            est = f.estimate()
            if est is not None:
                out[s] = est
        return out
