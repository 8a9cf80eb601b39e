"""CommandValidator and MessageValidator: limits, age, sequence order, lease, counters, config."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from typedconfig import ConfigError, load_section
from wire.command import CommandLimits
from wire.protocol import (
    Command,
    CommandValidator,
    EStop,
    EStopAction,
    EStopValidator,
    FromFuture,
    Header,
    Heartbeat,
    LeaseHeld,
    MessageValidator,
    OutOfOrder,
    OutOfRange,
    ProtocolError,
    Replayed,
    Role,
    Sender,
    SeqJump,
    SequenceTracker,
    Stale,
    ValidatorConfig,
    WrongType,
    encode,
)
from wire.protocol.clock_offset import OffsetEstimate

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
CFG = ValidatorConfig(max_age_s=0.1, max_future_s=0.05, lease_timeout_s=0.5)


def cmd(left: float = 0.05, right: float = 0.05, spine: float = 0.0, flags: int = 0) -> Command:
    return Command(left, right, spine, flags)


def test_valid_command_is_accepted_and_counted() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    got = v.accept(s.seal(cmd(0.05, 0.04, 0.1), T0), T0 + 2 * MS)
    assert (got.left_m, got.right_m, got.spine_rad, got.header.seq) == (0.05, 0.04, 0.1, 1)
    assert (v.accepted, v.rejected, v.rejections) == (1, 0, {})
    assert v.last_command == got
    assert v.last_accept_ns == T0 + 2 * MS


def test_command_outside_limits_is_out_of_range_and_names_the_limits() -> None:
    v, s = CommandValidator(CFG, CommandLimits(stride_max=0.08)), Sender(1)
    with pytest.raises(OutOfRange, match=r"outside strides \[-0.08, 0.08\] m, spine ±0.3 rad"):
        v.accept(s.seal(cmd(left=0.09), T0), T0)
    assert v.rejections == {"out_of_range": 1}


def test_stop_command_with_out_of_range_values_is_refused_too() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    with pytest.raises(OutOfRange):
        v.accept(s.seal(cmd(spine=1.0, flags=1), T0), T0)


def test_command_older_than_max_age_is_stale() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    with pytest.raises(
        Stale, match=r"0.1010 s old \(no clock estimate for this sender yet\); max age 0.1 s"
    ):
        v.accept(s.seal(cmd(), T0), T0 + 101 * MS)
    assert v.rejections == {"stale": 1}


def test_command_exactly_at_max_age_is_accepted() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    v.accept(s.seal(cmd(), T0), T0 + 100 * MS)


def test_command_from_the_future_beyond_skew_is_refused() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    with pytest.raises(FromFuture, match="its heartbeats give the estimate"):
        v.accept(s.seal(cmd(), T0 + 51 * MS), T0)
    v.accept(s.seal(cmd(), T0 + 50 * MS), T0)


def test_same_buffer_twice_is_replayed() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    buf = s.seal(cmd(), T0)
    v.accept(buf, T0)
    with pytest.raises(Replayed, match=r"seq 1 from session \w+ already accepted"):
        v.accept(buf, T0 + MS)


def test_lower_sequence_number_is_out_of_order() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    first = s.seal(cmd(), T0)
    second = s.seal(cmd(), T0)
    v.accept(second, T0)
    with pytest.raises(OutOfOrder, match="below the last accepted 2"):
        v.accept(first, T0)


def test_gaps_in_sequence_numbers_are_allowed() -> None:
    v = CommandValidator(CFG)
    v.accept(encode(Command(0, 0, 0, 0, Header(1, 5, T0))), T0)
    v.accept(encode(Command(0, 0, 0, 0, Header(1, 90, T0))), T0)


def test_rejected_command_does_not_advance_the_sequence() -> None:
    v = CommandValidator(CFG)
    with pytest.raises(OutOfRange):
        v.accept(encode(Command(1.0, 0, 0, 0, Header(1, 100, T0))), T0)
    v.accept(encode(Command(0, 0, 0, 0, Header(1, 2, T0))), T0)


def test_wrong_message_type_on_the_command_key_is_refused() -> None:
    v = CommandValidator(CFG)
    with pytest.raises(WrongType):
        v.accept(encode(EStop(EStopAction.ESTOP, Header(1, 1, T0))), T0)
    assert v.rejections == {"type": 1}


def test_counters_sum_to_the_number_of_rejections() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    bufs = [b"", b"junk" * 10, s.seal(cmd(left=1.0), T0), s.seal(cmd(), T0 - 200 * MS)]
    for buf in bufs:
        with pytest.raises(ProtocolError):
            v.accept(buf, T0)
    assert v.rejected == sum(v.rejections.values()) == 4
    assert v.rejections == {"truncated": 1, "magic": 1, "out_of_range": 1, "stale": 1}


# -- the lease ------------------------------------------------------------------------------


def test_second_session_is_refused_while_the_holder_is_live() -> None:
    v, a, b = CommandValidator(CFG), Sender(0xA), Sender(0xB)
    v.accept(a.seal(cmd(), T0), T0)
    with pytest.raises(LeaseHeld, match="session 000000000000000a holds the command lease"):
        v.accept(b.seal(cmd(), T0 + 100 * MS), T0 + 100 * MS)
    assert v.rejections == {"lease": 1}
    assert v.lease_holder == 0xA


def test_holder_keeps_the_lease_by_commanding() -> None:
    v, a, b = CommandValidator(CFG), Sender(0xA), Sender(0xB)
    for k in range(10):
        t = T0 + k * 400 * MS
        v.accept(a.seal(cmd(), t), t)
        with pytest.raises(LeaseHeld):
            v.accept(b.seal(cmd(), t + 300 * MS), t + 300 * MS)


def test_new_session_takes_the_lease_after_the_timeout() -> None:
    # An offboard restart: new session id, the old one is silent.
    v, old, new = CommandValidator(CFG), Sender(0xA), Sender(0xB)
    v.accept(old.seal(cmd(), T0), T0)
    t = T0 + 500 * MS
    v.accept(new.seal(cmd(), t), t)
    assert v.lease_holder == 0xB
    assert not v.lease_live(t + 500 * MS)


def test_old_session_is_refused_after_a_takeover() -> None:
    v, old, new = CommandValidator(CFG), Sender(0xA), Sender(0xB)
    v.accept(old.seal(cmd(), T0), T0)
    t = T0 + 600 * MS
    v.accept(new.seal(cmd(), t), t)
    with pytest.raises(LeaseHeld):
        v.accept(old.seal(cmd(), t + MS), t + MS)


def test_invalid_commands_from_the_holder_do_not_renew_the_lease() -> None:
    v, a, b = CommandValidator(CFG), Sender(0xA), Sender(0xB)
    v.accept(a.seal(cmd(), T0), T0)
    with pytest.raises(OutOfRange):
        v.accept(a.seal(cmd(left=1.0), T0 + 400 * MS), T0 + 400 * MS)
    v.accept(b.seal(cmd(), T0 + 500 * MS), T0 + 500 * MS)


def test_stop_commands_renew_the_lease() -> None:
    v, a, b = CommandValidator(CFG), Sender(0xA), Sender(0xB)
    v.accept(a.seal(cmd(), T0), T0)
    v.accept(a.seal(cmd(0, 0, 0, flags=1), T0 + 400 * MS), T0 + 400 * MS)
    with pytest.raises(LeaseHeld):
        v.accept(b.seal(cmd(), T0 + 600 * MS), T0 + 600 * MS)


def test_no_lease_before_the_first_command() -> None:
    v = CommandValidator(CFG)
    assert v.lease_holder is None
    assert not v.lease_live(T0)


# -- other message streams ------------------------------------------------------------------


def test_replayed_reset_is_refused() -> None:
    v, s = MessageValidator(EStop, CFG), Sender(3)
    buf = s.seal(EStop(EStopAction.RESET), T0)
    assert v.accept(buf, T0).action is EStopAction.RESET
    with pytest.raises(Replayed):
        v.accept(buf, T0 + MS)
    assert (v.accepted, v.rejections) == (1, {"replayed": 1})


@pytest.mark.parametrize("skew_ms", [-5000, -150, 60, 5000])
def test_an_estop_is_accepted_whatever_its_stamp_and_the_check_it_failed_is_counted(
    skew_ms: int,
) -> None:
    v, s = EStopValidator(CFG), Sender(3)
    got = v.accept(s.seal(EStop(EStopAction.ESTOP), T0 + skew_ms * MS), T0)
    assert got.action is EStopAction.ESTOP
    assert (v.accepted, v.rejections) == (1, {})
    reason = "stale" if skew_ms < 0 else "future"
    assert v.overridden == {reason: 1}
    assert v.last_override is not None and v.last_override.reason == reason


def test_a_replayed_estop_is_accepted_again() -> None:
    v, s = EStopValidator(CFG), Sender(3)
    buf = s.seal(EStop(EStopAction.ESTOP), T0)
    v.accept(buf, T0)
    assert v.accept(buf, T0 + MS).action is EStopAction.ESTOP
    assert v.overridden == {"replayed": 1}


def test_an_estop_with_a_huge_sequence_number_does_not_lock_the_session_out() -> None:
    v, s = EStopValidator(CFG), Sender(3)
    v.accept(s.seal(EStop(EStopAction.RESET), T0), T0)
    v.accept(encode(EStop(EStopAction.ESTOP, Header(3, 2**64 - 1, T0))), T0)
    assert v.overridden == {"seq_jump": 1}
    assert v.accept(s.seal(EStop(EStopAction.RESET), T0), T0).action is EStopAction.RESET


@pytest.mark.parametrize("action", [EStopAction.RESET, EStopAction.ARM])
def test_reset_and_arm_keep_the_age_check(action: EStopAction) -> None:
    v, s = EStopValidator(CFG), Sender(3)
    with pytest.raises(Stale):
        v.accept(s.seal(EStop(action), T0 - 150 * MS), T0)
    assert (v.accepted, v.rejections, v.overridden) == (0, {"stale": 1}, {})


def test_an_estop_that_does_not_decode_is_refused() -> None:
    v = EStopValidator(CFG)
    buf = bytearray(Sender(3).seal(EStop(EStopAction.ESTOP), T0))
    buf[-1] = 9  # no such action
    with pytest.raises(OutOfRange):
        v.accept(bytes(buf), T0)
    assert v.rejections == {"out_of_range": 1}


def test_a_sequence_number_far_ahead_is_refused_and_does_not_advance_the_session() -> None:
    v, s = CommandValidator(CFG), Sender(1)
    v.accept(s.seal(cmd(), T0), T0)
    with pytest.raises(SeqJump, match=r"at most 1000000 \(max_seq_jump\)"):
        v.accept(encode(Command(0.05, 0.05, 0.0, 0, Header(1, 2**64 - 1, T0))), T0)
    assert v.rejections == {"seq_jump": 1}
    assert v.accept(s.seal(cmd(), T0 + MS), T0 + MS).header.seq == 2


def test_a_jump_of_exactly_the_window_is_accepted() -> None:
    v = MessageValidator(Heartbeat, ValidatorConfig(max_seq_jump=10))
    v.accept(encode(Heartbeat(Role.OFFBOARD, 1.0, header=Header(1, 5, T0))), T0)
    v.accept(encode(Heartbeat(Role.OFFBOARD, 1.0, header=Header(1, 15, T0))), T0)
    with pytest.raises(SeqJump):
        v.accept(encode(Heartbeat(Role.OFFBOARD, 1.0, header=Header(1, 26, T0))), T0)


def test_stale_heartbeat_is_refused() -> None:
    v, s = MessageValidator(Heartbeat, CFG), Sender(3)
    with pytest.raises(Stale):
        v.accept(s.seal(Heartbeat(Role.ONBOARD, 1.0), T0), T0 + 200 * MS)


def test_message_validator_refuses_other_types() -> None:
    v, s = MessageValidator(Heartbeat, CFG), Sender(3)
    with pytest.raises(WrongType):
        v.accept(s.seal(cmd(), T0), T0)


def test_sender_numbers_messages_from_one() -> None:
    s = Sender(9)
    v = MessageValidator(Command, CFG)
    assert [v.accept(s.seal(cmd(), T0), T0).header.seq for _ in range(3)] == [1, 2, 3]


def test_sender_picks_a_random_non_zero_session() -> None:
    assert Sender().session != 0
    assert Sender().session != Sender().session


def test_sequence_tracker_forgets_the_least_recent_session() -> None:
    t = SequenceTracker(max_sessions=2)
    for session in (1, 2, 3):
        t.commit(Header(session, 10, 0))
    assert (t.last(1), t.last(2), t.last(3)) == (None, 10, 10)


# -- config -----------------------------------------------------------------------------------


def test_validator_config_loads_from_a_mapping() -> None:
    cfg = load_section(
        {"max_age_s": 0.2, "lease_timeout_s": 1}, ValidatorConfig, "f.yaml", "protocol"
    )
    assert (cfg.max_age_s, cfg.lease_timeout_s) == (0.2, 1.0)


def test_validator_config_unknown_key_names_file_and_key() -> None:
    with pytest.raises(ConfigError, match=r"f.yaml: protocol.lease: unknown key; allowed keys: "):
        load_section({"lease": 1}, ValidatorConfig, "f.yaml", "protocol")


def test_validator_config_out_of_range_names_the_range() -> None:
    with pytest.raises(
        ConfigError, match=r"protocol.max_age_s: 0.0 is out of range; allowed \[0.001, 10.0\]"
    ):
        load_section({"max_age_s": 0.0}, ValidatorConfig, "f.yaml", "protocol")


@given(last=st.integers(0, 2**64 - 1), seq=st.integers(0, 2**64 - 1), window=st.integers(1, 2**63))
def test_a_known_session_is_accepted_exactly_within_its_sequence_window(
    last: int, seq: int, window: int
) -> None:
    t = SequenceTracker(max_jump=window)
    t.commit(Header(7, last, 0))
    try:
        t.check(Header(7, seq, 0))
    except (Replayed, OutOfOrder, SeqJump):
        accepted = False
    else:
        accepted = True
    assert accepted == (last < seq <= last + window)
    assert t.last(7) == last  # checking never moves the sequence state


# -- ages through the sender's clock estimate ---------------------------------------------


def _estimate(offset_s: float, uncertainty_ms: float = 0.0) -> OffsetEstimate:
    return OffsetEstimate(round(offset_s * 1e9), round(uncertainty_ms * MS), 0, 1)


def test_command_from_a_clock_3_s_ahead_is_fresh_through_its_estimate() -> None:
    v = CommandValidator(CFG, clock=lambda _s: _estimate(3.0))
    buf = Sender(3).seal(cmd(), T0 + 3_000 * MS + 5 * MS)  # 5 ms old on the sender's clock
    assert v.accept(buf, T0 + 10 * MS).header.seq == 1


def test_command_from_a_clock_3_s_behind_is_refused_without_an_estimate() -> None:
    v = CommandValidator(CFG)
    with pytest.raises(Stale, match="no clock estimate for this sender yet"):
        v.accept(Sender(3).seal(cmd(), T0 - 3_000 * MS), T0)


def test_age_through_the_estimate_still_refuses_old_messages() -> None:
    v = CommandValidator(CFG, clock=lambda _s: _estimate(-3.0, 1.0))
    buf = Sender(3).seal(cmd(), T0 - 3_000 * MS - 102 * MS)
    with pytest.raises(Stale, match=r"sender clock -3.000000 s ± 0.001000 s"):
        v.accept(buf, T0)


def test_the_estimate_uncertainty_widens_both_bounds() -> None:
    s = Sender(3)
    v = CommandValidator(CFG, clock=lambda _s: _estimate(0.0, 2.0))
    assert v.accept(s.seal(cmd(), T0 - 101 * MS), T0).header.seq == 1
    assert v.accept(s.seal(cmd(), T0 + 51 * MS), T0).header.seq == 2


def test_the_estimate_is_looked_up_for_the_senders_session() -> None:
    seen: list[int] = []
    v = MessageValidator(EStop, CFG, clock=lambda s: seen.append(s) or None)  # type: ignore[func-returns-value]
    v.accept(Sender(0xBEEF).seal(EStop(EStopAction.RESET), T0), T0)
    assert seen == [0xBEEF]


def test_heartbeats_are_not_aged_when_the_validator_is_told_so() -> None:
    v = MessageValidator(Heartbeat, CFG, check_age=False)
    hb = Sender(3).seal(Heartbeat(Role.ONBOARD, 1.0), T0 - 3_600_000 * MS)
    assert v.accept(hb, T0).role is Role.ONBOARD
