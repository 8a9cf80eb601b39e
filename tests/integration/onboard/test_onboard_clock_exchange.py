"""The onboard's side of the heartbeat clock exchange, over real zenoh, in lockstep.

The test plays an offboard whose wall clock reads ``SHIFT_NS`` ahead of the robot's: it stamps
with that clock and echoes the onboard's heartbeats with its own receive times.
"""

from __future__ import annotations

import threading
import time

from onboard.config import TelemetryConfig
from tests.integration.onboard.conftest import ROBOT_ID, Harness, wait_until
from wire.log_reader import read_log
from wire.protocol import Command, Echo, Heartbeat, Mode, Role, Sender, heartbeat_key

SHIFT_NS = 2_000_000_000


class SkewedPeer:
    """An offboard on a clock ``shift_ns`` ahead, echoing the onboard's latest heartbeat."""

    def __init__(self, h: Harness, shift_ns: int = SHIFT_NS) -> None:
        self.h = h
        self.shift_ns = shift_ns
        self.sender = Sender()
        self._lock = threading.Lock()
        self.last: Echo | None = None
        h.peer.subscribe(heartbeat_key(ROBOT_ID, "onboard"), self._on_onboard)

    def now_ns(self) -> int:
        return time.time_ns() + self.shift_ns

    def _on_onboard(self, _key: str, payload: bytes) -> None:
        from wire.protocol import decode

        rx = self.now_ns()
        hb = decode(payload, Heartbeat)
        with self._lock:
            self.last = Echo(hb.header.session, hb.header.stamp_ns, rx)

    def heartbeat(self) -> None:
        with self._lock:
            echoes = () if self.last is None else (self.last,)
        msg = Heartbeat(Role.OFFBOARD, 1.0, echoes)
        self.h.send_raw(self.sender.seal(msg, self.now_ns()), "heartbeat")

    def command(self) -> bool:
        v = self.h.svc.command_validator
        before = v.accepted
        self.h.send_raw(self.sender.seal(Command(0.05, 0.05, 0.0), self.now_ns()))
        return v.accepted > before

    def exchange(self) -> None:
        """Tick (onboard heartbeats go out) and answer until the onboard has an estimate."""

        def estimated() -> bool:
            self.h.tick(10)
            self.heartbeat()
            return self.h.svc.clocks.estimate(self.sender.session) is not None

        assert wait_until(estimated), "the onboard never estimated the peer's clock"


def test_commands_from_a_skewed_clock_are_refused_until_its_heartbeats_give_an_estimate(
    harness,
) -> None:
    h = harness()
    peer = SkewedPeer(h)
    assert not peer.command()
    assert h.svc.rejections().get("future") == 1
    peer.exchange()
    assert peer.command()


def test_state_reports_the_peer_clock_offset_uncertainty_and_round_trip(harness) -> None:
    h = harness()
    peer = SkewedPeer(h)
    peer.exchange()
    h.states.clear()
    assert wait_until(lambda: (h.tick(), bool(h.states))[1])
    (clock,) = [c for c in h.states[-1].clocks if c.session == peer.sender.session]
    assert abs(clock.offset_s - SHIFT_NS / 1e9) <= clock.uncertainty_s + 1e-6
    assert clock.rtt_s >= 0.0
    assert abs(clock.uncertainty_s - clock.rtt_s / 2) <= 1e-9  # half the round trip, in ns
    assert clock.jumps == 0


def test_a_jump_of_the_peer_clock_is_reported_and_its_commands_refused(harness) -> None:
    h = harness()
    peer = SkewedPeer(h)
    peer.exchange()
    peer.shift_ns += 1_000_000_000  # the peer's clock steps a second ahead
    for _ in range(3):
        h.tick(10)
        peer.heartbeat()
    assert h.svc.clocks.estimate(peer.sender.session).jumps == 1  # type: ignore[union-attr]
    assert not peer.command()
    assert h.svc.rejections_by_key["cmd"] == {"future": 1}
    # Its heartbeats still feed the exchange but no longer count as alive: they are from the future.
    assert h.svc.rejections_by_key["heartbeat"]["future"] >= 1


def test_a_jump_of_the_peer_clock_is_listed_in_the_states_faults(harness) -> None:
    h = harness()
    peer = SkewedPeer(h)
    peer.exchange()
    peer.shift_ns += 1_000_000_000
    for _ in range(3):
        h.tick(10)
        peer.heartbeat()
    h.states.clear()
    assert wait_until(lambda: (h.tick(), bool(h.states))[1])
    state = h.states[-1]
    assert any("jumped by +" in f and "max_jump_s" in f for f in state.faults), state.faults
    assert state.mode is not Mode.FAULT  # reported, not latched


def test_heartbeat_rejections_are_recorded_once_per_second_with_their_count(
    harness, tmp_path
) -> None:
    h = harness(telemetry=TelemetryConfig(log_dir=str(tmp_path)))
    hb = h.sender.seal(Heartbeat(Role.OFFBOARD, 1.0), time.time_ns())
    h.send_raw(hb, "heartbeat")
    t0 = time.monotonic()
    for _ in range(20):
        h.send_raw(hb, "heartbeat")  # replays
    elapsed = time.monotonic() - t0
    h.svc.close()
    (log,) = tmp_path.glob("onboard-*.mcap")
    records = [m for c, _t, m in read_log(log) if c == "/rejection"]
    assert all(r["key"] == "heartbeat" and r["reason"] == "replayed" for r in records)
    assert sum(r["count"] for r in records) == 20
    # One at once, at most one per further second, and what was still pending at close.
    assert len(records) <= 2 + int(elapsed)
