"""Validators on a secure link: the lease and sequence state belong to (identity, session)."""

from __future__ import annotations

import pytest

from wire.protocol import (
    Command,
    CommandValidator,
    EStop,
    EStopAction,
    EStopValidator,
    LeaseHeld,
    NotPermitted,
    Sender,
    SessionOwners,
    ValidatorConfig,
)

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
CFG = ValidatorConfig(max_age_s=0.1, max_future_s=0.05, lease_timeout_s=0.5)


def sender(session: int, seq: int = 0) -> Sender:
    s = Sender(session)
    s.seq = seq
    return s


def test_a_copied_session_id_of_another_identity_does_not_take_a_live_lease() -> None:
    v, planner = CommandValidator(CFG), Sender(0xA)
    v.accept(planner.seal(Command(0.05, 0.05, 0.0), T0), T0, sender="planner-A")
    thief = sender(0xA, planner.seq + 1000)
    with pytest.raises(LeaseHeld, match="session 000000000000000a of operator refused"):
        v.accept(thief.seal(Command(0.0, 0.0, 0.0, 1), T0 + MS), T0 + MS, sender="operator")
    assert (v.lease_holder, v.lease_identity) == (0xA, "planner-A")


def test_a_copied_session_id_does_not_move_the_owners_sequence() -> None:
    v, planner = CommandValidator(CFG), Sender(0xA)
    v.accept(planner.seal(Command(0.05, 0.05, 0.0), T0), T0, sender="planner-A")
    # Once the lease lapses the other identity may command, under its own sequence state.
    late = T0 + 600 * MS
    v.accept(sender(0xA, 10**5).seal(Command(0.0, 0.0, 0.0), late), late, sender="operator")
    v.accept(planner.seal(Command(0.05, 0.05, 0.0), late + 600 * MS), late + 600 * MS, "planner-A")
    assert v.lease_identity == "planner-A"


def test_reset_and_arm_from_a_sender_that_may_not_release_are_refused() -> None:
    v, s = EStopValidator(CFG), Sender(1)
    for action in (EStopAction.RESET, EStopAction.ARM):
        with pytest.raises(NotPermitted, match=f"{action.name} from session .* of planner-A"):
            v.accept(s.seal(EStop(action), T0), T0, "planner-A", may_release=False)
    assert v.rejections == {"permission": 2}


def test_an_estop_is_applied_from_any_sender() -> None:
    v = EStopValidator(CFG)
    msg = v.accept(Sender(1).seal(EStop(EStopAction.ESTOP), T0), T0, "planner-A", False)
    assert msg.action is EStopAction.ESTOP


def test_a_session_belongs_to_the_identity_first_heard_with_it() -> None:
    owners = SessionOwners()
    owners.claim(0xA, "planner-A")
    owners.claim(0xA, "planner-A")
    with pytest.raises(NotPermitted, match="session 000000000000000a from operator refused"):
        owners.claim(0xA, "operator")
    assert owners.owner(0xA) == "planner-A"


def test_session_owners_forget_the_least_recent_beyond_the_limit() -> None:
    owners = SessionOwners(max_sessions=2)
    for sid in (1, 2, 3):
        owners.claim(sid, f"planner-{sid}")
    assert (owners.owner(1), owners.owner(3)) == (None, "planner-3")
