"""The clock offset filters: NTP's four-timestamp exchange, the minimum-delay window, jumps."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from wire.protocol.clock_offset import (
    ArrivalOffset,
    ClockSyncConfig,
    OffsetFilter,
    PeerClocks,
    exchange,
)

MS = 1_000_000
S = 1_000_000_000
HOUR = 3600 * S
T0 = 1_700_000_000 * S


def one_exchange(
    offset: int, t1: int, out_ns: int, back_ns: int, turnaround: int = MS
) -> tuple[int, int, int, int]:
    """Stamps of an exchange with a peer whose clock reads ``offset`` ahead of the local one."""
    t2 = t1 + out_ns + offset
    t3 = t2 + turnaround
    t4 = t3 - offset + back_ns
    return t1, t2, t3, t4


def test_symmetric_exchange_gives_the_exact_offset_and_the_round_trip() -> None:
    offset, delay = exchange(*one_exchange(3 * S, T0, 2 * MS, 2 * MS))
    assert offset == 3 * S
    assert delay == 4 * MS


def test_the_estimate_is_the_minimum_delay_exchange_of_the_window() -> None:
    f = OffsetFilter(ClockSyncConfig(window=4))
    f.add(*one_exchange(-S, T0, 20 * MS, 1 * MS))  # asymmetric, slow: offset off by 9.5 ms
    f.add(*one_exchange(-S, T0 + S, 1 * MS, 1 * MS))
    f.add(*one_exchange(-S, T0 + 2 * S, 5 * MS, 30 * MS))
    est = f.estimate()
    assert est is not None
    assert est.offset_ns == -S
    assert est.rtt_ns == 2 * MS
    assert est.uncertainty_ns == MS


def test_an_old_fast_exchange_leaves_the_window() -> None:
    f = OffsetFilter(ClockSyncConfig(window=2))
    f.add(*one_exchange(0, T0, MS, MS))
    f.add(*one_exchange(0, T0 + S, 3 * MS, 3 * MS))
    f.add(*one_exchange(0, T0 + 2 * S, 4 * MS, 4 * MS))
    assert f.estimate().rtt_ns == 6 * MS  # type: ignore[union-attr]


def test_no_estimate_before_the_first_exchange() -> None:
    assert OffsetFilter().estimate() is None


def test_exchanges_slower_than_max_rtt_or_with_negative_delay_are_discarded() -> None:
    f = OffsetFilter(ClockSyncConfig(max_rtt_s=0.1))
    f.add(*one_exchange(0, T0, 100 * MS, 100 * MS))
    f.add(T0, T0 + 10 * MS, T0 + 50 * MS, T0 + 20 * MS)  # turnaround longer than the round trip
    assert f.estimate() is None
    assert f.discarded == 2


def test_a_jump_beyond_the_bound_is_reported_and_the_old_estimate_kept() -> None:
    f = OffsetFilter(ClockSyncConfig(window=4, max_jump_s=0.05))
    for k in range(4):
        f.add(*one_exchange(0, T0 + k * S, MS, MS))
    u = f.add(*one_exchange(200 * MS, T0 + 5 * S, MS, MS))
    assert u.jump_ns == 200 * MS
    assert not u.resynced
    assert u.estimate is not None and u.estimate.offset_ns == 0
    assert f.jumps == 1


def test_a_jump_that_persists_for_a_whole_window_is_adopted_and_counted_once() -> None:
    f = OffsetFilter(ClockSyncConfig(window=3, max_jump_s=0.05))
    f.add(*one_exchange(0, T0, MS, MS))
    updates = [f.add(*one_exchange(S, T0 + k * S, MS, MS)) for k in range(1, 4)]
    assert [u.resynced for u in updates] == [False, False, True]
    assert f.estimate().offset_ns == S  # type: ignore[union-attr]
    assert f.jumps == 1


def test_a_single_outlier_followed_by_agreeing_exchanges_is_one_reported_jump() -> None:
    f = OffsetFilter(ClockSyncConfig(window=3, max_jump_s=0.05))
    f.add(*one_exchange(0, T0, MS, MS))
    f.add(*one_exchange(S, T0 + S, MS, MS))
    f.add(*one_exchange(0, T0 + 2 * S, MS, MS))
    assert f.estimate().offset_ns == 0  # type: ignore[union-attr]
    assert f.jumps == 1


def test_offsets_within_the_uncertainty_are_not_jumps() -> None:
    f = OffsetFilter(ClockSyncConfig(max_jump_s=0.001))
    f.add(*one_exchange(0, T0, MS, MS))
    f.add(*one_exchange(0, T0 + S, 40 * MS, 1 * MS))  # asymmetry moves the sample 19.5 ms
    assert f.jumps == 0


def test_the_estimate_converges_from_the_first_exchange() -> None:
    f = OffsetFilter()
    u = f.add(*one_exchange(HOUR, T0, MS, MS))
    assert u.estimate is not None and u.estimate.offset_ns == HOUR


@settings(deadline=None)
@given(
    offset=st.integers(-HOUR, HOUR),
    delays=st.lists(
        st.tuples(st.integers(0, 200 * MS), st.integers(0, 200 * MS), st.integers(0, 50 * MS)),
        min_size=1,
        max_size=40,
    ),
)
def test_the_true_offset_is_always_within_the_reported_uncertainty(
    offset: int, delays: list[tuple[int, int, int]]
) -> None:
    f = OffsetFilter(ClockSyncConfig(window=8, max_rtt_s=1.0))
    for k, (out_ns, back_ns, turn) in enumerate(delays):
        f.add(*one_exchange(offset, T0 + k * 50 * MS, out_ns, back_ns, turn))
    est = f.estimate()
    assert est is not None
    assert abs(est.offset_ns - offset) <= est.uncertainty_ns + 1
    assert f.jumps == 0


@settings(deadline=None)
@given(
    offset=st.integers(-HOUR, HOUR),
    fast=st.integers(0, 2 * MS),
    slow=st.lists(st.integers(10 * MS, 200 * MS), max_size=7),
)
def test_one_fast_exchange_in_the_window_pins_the_estimate(
    offset: int, fast: int, slow: list[int]
) -> None:
    f = OffsetFilter(ClockSyncConfig(window=8, max_rtt_s=1.0))
    for k, d in enumerate(slow):
        f.add(*one_exchange(offset, T0 + k * S, d, 0))
    f.add(*one_exchange(offset, T0 + 9 * S, fast, fast))
    assert f.estimate().offset_ns == offset  # type: ignore[union-attr]


def test_arrival_offset_is_the_fastest_delivery_and_ages_are_delays_beyond_it() -> None:
    a = ArrivalOffset(ClockSyncConfig(window=10))
    skew = -3 * S  # the sender's clock is 3 s behind
    for k, delay in enumerate([5 * MS, 2 * MS, 7 * MS]):
        stamp = T0 + k * 10 * MS + skew
        a.add(stamp, T0 + k * 10 * MS + delay)
    assert a.estimate_ns() == -skew + 2 * MS
    assert a.age_ns(T0 + skew, T0 + 80 * MS) == 78 * MS


def test_arrival_offset_reports_a_sender_clock_step_as_a_jump() -> None:
    a = ArrivalOffset(ClockSyncConfig(window=2, max_jump_s=0.05))
    a.add(T0, T0 + MS)
    jump = a.add(T0 + 10 * MS + S, T0 + 10 * MS + MS)
    assert jump == -S
    assert a.jumps == 1


def test_peer_clocks_echo_the_heard_peers_and_learn_from_their_echoes() -> None:
    clocks = PeerClocks(max_echoes=2)
    for session in (1, 2, 3):
        clocks.heard(session, T0 + session, T0 + 10 + session)
    assert [e.session for e in clocks.echoes()] == [2, 3]
    assert clocks.estimate(2) is None
    clocks.exchange(2, *one_exchange(-S, T0, MS, MS))
    assert clocks.estimate(2).offset_ns == -S  # type: ignore[union-attr]
    assert set(clocks.estimates()) == {2}
