"""The client half of the heartbeat clock exchange, for tools that talk to an onboard briefly.

The onboard ages every command, RESET and ARM through its estimate of the sender's clock, and it
makes that estimate from the sender's heartbeats (``docs/protocol.md``, Clocks). A tool such as
``salamander estop --reset`` therefore sends a few heartbeats first: :meth:`ClockExchange.sync`
returns once the onboard has echoed a heartbeat of ours that carried the echo of one of its own,
i.e. once the onboard holds an estimate of this host's clock, and gives this side's estimate of
the onboard's clock (onboard minus this host). Messages sealed with :meth:`ClockExchange.seal`
keep this host's own stamps: the correction is the receiver's job.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from wire.link import Link
from wire.protocol import (
    Heartbeat,
    Message,
    MessageValidator,
    ProtocolError,
    Role,
    Sender,
    heartbeat_key,
)
from wire.protocol.clock_offset import OffsetEstimate, PeerClocks

HEARTBEAT_PERIOD_S = 0.05


class ClockExchange:
    """Heartbeats on ``heartbeat/offboard`` with echoes; learns from the onboard's echoes."""

    def __init__(
        self,
        link: Link,
        robot_id: str,
        sender: Sender | None = None,
        role: Role = Role.OPERATOR,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.sender = sender or Sender()
        self.role = role
        self._wall_ns = wall_ns
        self._t0 = time.monotonic()
        self._lock = threading.Lock()
        self._clocks = PeerClocks()
        self._onboard: int | None = None
        self._first_echo_t1: int | None = None
        self._known = threading.Event()
        self._validator = MessageValidator(Heartbeat, check_age=False)
        self._publish = link.publisher(heartbeat_key(robot_id, "offboard"), urgent=True)
        link.subscribe(heartbeat_key(robot_id, "onboard"), self._on_heartbeat)

    def seal(self, msg: Message) -> bytes:
        """``msg`` encoded with this process's session, the next sequence number and now."""
        with self._lock:
            return self.sender.seal(msg, self._wall_ns())

    def send_heartbeat(self) -> None:
        """Publish one heartbeat carrying the echo of the onboard's latest one."""
        with self._lock:
            echoes = self._clocks.echoes()
            stamp = self._wall_ns()
            data = self.sender.seal(
                Heartbeat(self.role, time.monotonic() - self._t0, echoes), stamp
            )
            if echoes and self._first_echo_t1 is None:
                self._first_echo_t1 = stamp
        self._publish(data)

    def estimate(self) -> OffsetEstimate | None:
        """This side's estimate of the onboard's clock (onboard minus this host), or None."""
        with self._lock:
            return None if self._onboard is None else self._clocks.estimate(self._onboard)

    @property
    def onboard_knows_us(self) -> bool:
        """True once the onboard has an estimate of this host's clock."""
        return self._known.is_set()

    def sync(self, timeout_s: float) -> OffsetEstimate | None:
        """Exchange heartbeats until both sides have an estimate; None after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.send_heartbeat()
            if self._known.wait(HEARTBEAT_PERIOD_S):
                est = self.estimate()
                if est is not None:
                    return est
        return None

    def _on_heartbeat(self, _key: str, payload: bytes) -> None:
        now_ns = self._wall_ns()
        try:
            hb = self._validator.accept(payload, now_ns)
        except ProtocolError:
            return
        h = hb.header
        with self._lock:
            self._onboard = h.session
            self._clocks.heard(h.session, h.stamp_ns, now_ns)
            for echo in hb.echoes:
                if echo.session != self.sender.session:
                    continue
                self._clocks.exchange(h.session, echo.t1_ns, echo.t2_ns, h.stamp_ns, now_ns)
                if self._first_echo_t1 is not None and echo.t1_ns >= self._first_echo_t1:
                    self._known.set()
                break


__all__ = ["HEARTBEAT_PERIOD_S", "ClockExchange"]
