"""Receive-side validation: sequence order and window, age and (for commands) limits and the lease.

Pure: the receiver's clock is the argument ``now_ns`` (wall clock, ns since the Unix epoch).
Senders stamp with their own wall clock; a validator given ``clock`` (session -> the estimate of
that sender's clock, :mod:`wire.protocol.clock_offset`) ages each message on the receiver's
clock through that estimate. Without an estimate for a session the clocks are taken as equal.
An e-stop request is the exception: once it decodes it is applied whatever its stamp or sequence
(``EStopValidator``).

On a secure link every ``accept`` also takes ``sender``, the authenticated identity the sample
came from (:mod:`wire.security`): sequence state and the command lease are then kept per
(identity, session), so a session id copied by another identity is a different sender and never
holds or takes the lease. ``sender=None`` (a plaintext link) keys by session alone.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from typedconfig.fields import bounded
from wire.command import CommandLimits, LocomotionCommand
from wire.protocol.clock_offset import OffsetEstimate
from wire.protocol.codec import decode
from wire.protocol.errors import (
    FromFuture,
    LeaseHeld,
    NotPermitted,
    OutOfOrder,
    OutOfRange,
    ProtocolError,
    Replayed,
    SeqJump,
    Stale,
)
from wire.protocol.messages import Command, EStop, EStopAction, Header

T = TypeVar("T")

#: session -> the estimate of that sender's clock (None before its first heartbeat exchange)
ClockLookup = Callable[[int], OffsetEstimate | None]
#: (authenticated identity or None, session): who a message is from
SenderKey = tuple[str | None, int]


def _who(session: int, sender: str | None) -> str:
    return f"session {session:016x}" + ("" if sender is None else f" of {sender}")


class SessionOwners:
    """The identity each session id was first heard from (the ``max_sessions`` most recent).

    A session id is random and belongs to the identity that used it first; the same id from
    another identity (copied from a State or a capture) is refused, so it cannot feed that
    session's clock estimate or sequence state.
    """

    def __init__(self, max_sessions: int = 64) -> None:
        self._owner: OrderedDict[int, str] = OrderedDict()
        self._max = max_sessions

    def claim(self, session: int, sender: str) -> None:
        """Record ``sender`` as the owner of ``session``; NotPermitted if another owns it."""
        owner = self._owner.get(session)
        if owner is not None and owner != sender:
            raise NotPermitted(
                f"session {session:016x} from {sender} refused: it belongs to {owner}"
            )
        self._owner[session] = sender
        self._owner.move_to_end(session)
        while len(self._owner) > self._max:
            self._owner.popitem(last=False)

    def owner(self, session: int) -> str | None:
        """The identity that owns ``session`` (None if unknown)."""
        return self._owner.get(session)


@dataclass(frozen=True)
class ValidatorConfig:
    """Receive rules: max message age and clock skew (s), command lease (s), sessions remembered,
    and how far one message may move a session's sequence number ahead."""

    max_age_s: float = bounded(0.1, 0.001, 10.0)
    max_future_s: float = bounded(0.05, 0.0, 10.0)
    lease_timeout_s: float = bounded(0.5, 0.01, 60.0)
    max_sessions: int = bounded(64, 1, 4096)
    max_seq_jump: int = bounded(1_000_000, 1, 2**63)


class SequenceTracker:
    """Last accepted sequence number per sender session (least recently used ones forgotten).

    A sender counts every message it sends on all keys, so gaps are normal; a jump beyond
    ``max_jump`` is not, and accepting it would let one forged packet lock the session out.
    """

    def __init__(self, max_sessions: int = 64, max_jump: int = 1_000_000) -> None:
        self._last: OrderedDict[SenderKey, int] = OrderedDict()
        self._max = max_sessions
        self._max_jump = max_jump

    def check(self, header: Header, sender: str | None = None) -> None:
        """Raise Replayed / OutOfOrder / SeqJump unless ``header.seq`` is within
        (last, last + max_jump] for a known sender."""
        last = self._last.get((sender, header.session))
        if last is None:
            return
        who = _who(header.session, sender)
        if header.seq == last:
            raise Replayed(f"seq {header.seq} from {who} already accepted")
        if header.seq < last:
            raise OutOfOrder(f"seq {header.seq} from {who} is below the last accepted {last}")
        if header.seq - last > self._max_jump:
            raise SeqJump(
                f"seq {header.seq} from {who} is {header.seq - last} "
                f"ahead of the last accepted {last}; at most {self._max_jump} (max_seq_jump)"
            )

    def commit(self, header: Header, sender: str | None = None) -> None:
        """Record ``header`` as the sender's newest accepted message."""
        key = (sender, header.session)
        self._last[key] = header.seq
        self._last.move_to_end(key)
        while len(self._last) > self._max:
            self._last.popitem(last=False)

    def last(self, session: int, sender: str | None = None) -> int | None:
        """The last accepted sequence number of ``session`` (None if unknown)."""
        return self._last.get((sender, session))


def check_age(
    header: Header,
    now_ns: int,
    max_age_s: float,
    max_future_s: float,
    clock: OffsetEstimate | None = None,
) -> None:
    """Raise Stale if the message is older than ``max_age_s``, FromFuture if too far ahead.

    With ``clock`` (the sender's clock minus this one) the stamp is moved onto this clock first
    and the estimate's uncertainty is allowed on both bounds; without it the clocks are equal.
    """
    if clock is None:
        stamp, slack, basis = header.stamp_ns, 0, "no clock estimate for this sender yet"
    else:
        stamp, slack = clock.to_local_ns(header.stamp_ns), clock.uncertainty_ns
        basis = (
            f"sender clock {clock.offset_ns / 1e9:+.6f} s ± {clock.uncertainty_ns / 1e9:.6f} s "
            "from the heartbeat exchange"
        )
    age_ns = now_ns - stamp
    if age_ns - slack > max_age_s * 1e9:
        raise Stale(f"message is {age_ns / 1e9:.4f} s old ({basis}); max age {max_age_s} s")
    if -age_ns - slack > max_future_s * 1e9:
        raise FromFuture(
            f"message is stamped {-age_ns / 1e9:.4f} s ahead of this clock ({basis}); max skew "
            f"{max_future_s} s (its heartbeats give the estimate; is it sending them?)"
        )


class _Counting:
    """Shared accept/reject counters."""

    def __init__(self) -> None:
        self.accepted = 0
        self.rejections: dict[str, int] = {}

    @property
    def rejected(self) -> int:
        """Total number of rejected messages (the sum of ``rejections``)."""
        return sum(self.rejections.values())

    def _count(self, exc: ProtocolError) -> None:
        self.rejections[exc.reason] = self.rejections.get(exc.reason, 0) + 1


class MessageValidator(_Counting, Generic[T]):
    """Decode one message type and check its sequence order and age; counts by reason.

    Use one validator per key expression (zenoh orders samples per key, not across keys).
    ``clock`` gives each sender's clock estimate for the age check; ``check_age=False`` skips
    the age check (heartbeats: their stamps are what the clock estimate is made from).
    """

    def __init__(
        self,
        expected_type: type[T],
        cfg: ValidatorConfig | None = None,
        clock: ClockLookup | None = None,
        check_age: bool = True,
    ) -> None:
        super().__init__()
        self.cfg = cfg or ValidatorConfig()
        self.expected_type = expected_type
        self._clock = clock
        self._check_age = check_age
        self._seq = SequenceTracker(self.cfg.max_sessions, self.cfg.max_seq_jump)

    def accept(
        self, buf: bytes | bytearray | memoryview, now_ns: int, sender: str | None = None
    ) -> T:
        """The decoded message, or raise (and count) the ProtocolError that refuses it."""
        try:
            msg = decode(buf, self.expected_type)
            header: Header = msg.header  # type: ignore[attr-defined]
            self._check(header, now_ns, sender)
        except ProtocolError as exc:
            self._count(exc)
            raise
        self._seq.commit(header, sender)
        self.accepted += 1
        return msg

    def _check(self, header: Header, now_ns: int, sender: str | None = None) -> None:
        if self._check_age:
            est = None if self._clock is None else self._clock(header.session)
            check_age(header, now_ns, self.cfg.max_age_s, self.cfg.max_future_s, est)
        self._seq.check(header, sender)


class EStopValidator(MessageValidator[EStop]):
    """Validates the e-stop key: an ESTOP that decodes is always accepted.

    Stopping must not depend on the sender's clock, sequence or session: an ESTOP whose age or
    sequence check fails is accepted anyway, and the failure is counted in ``overridden`` (by
    reason) and kept in ``last_override`` for the caller to log. Such an ESTOP does not move the
    session's sequence state. RESET and ARM pass every check like any other message, and with
    ``may_release=False`` (a sender that is not an operator, on a secure link) are refused as
    ``permission``.
    """

    def __init__(
        self, cfg: ValidatorConfig | None = None, clock: ClockLookup | None = None
    ) -> None:
        super().__init__(EStop, cfg, clock)
        self.overridden: dict[str, int] = {}
        self.last_override: ProtocolError | None = None

    def accept(
        self,
        buf: bytes | bytearray | memoryview,
        now_ns: int,
        sender: str | None = None,
        may_release: bool = True,
    ) -> EStop:
        """The accepted EStop, or raise (and count) the ProtocolError that refuses it."""
        self.last_override = None
        try:
            msg = decode(buf, EStop)
            if msg.action is not EStopAction.ESTOP and not may_release:
                raise NotPermitted(
                    f"{msg.action.name} from {_who(msg.header.session, sender)} refused: only "
                    "an operator identity may reset or arm"
                )
        except ProtocolError as exc:
            self._count(exc)
            raise
        if msg.action is not EStopAction.ESTOP:
            return super().accept(buf, now_ns, sender)
        try:
            self._check(msg.header, now_ns, sender)
        except ProtocolError as exc:
            self.overridden[exc.reason] = self.overridden.get(exc.reason, 0) + 1
            self.last_override = exc
        else:
            self._seq.commit(msg.header, sender)
        self.accepted += 1
        return msg


class CommandValidator(_Counting):
    """Accept commands that decode, fit ``limits``, are fresh, in order and hold the lease.

    Checks run in this order and the first failure is the counted reason: decode (size, magic,
    version, type, lengths, finite, flags), limits, age, lease, sequence (order, then window). Only one offboard
    session commands at a time: another session is refused (``lease``) while the holder's last
    accepted command is younger than ``lease_timeout_s`` (receiver time); afterwards the next
    valid command from any session takes the lease.
    """

    def __init__(
        self,
        cfg: ValidatorConfig | None = None,
        limits: CommandLimits | None = None,
        clock: ClockLookup | None = None,
    ):
        super().__init__()
        self.cfg = cfg or ValidatorConfig()
        self._clock = clock
        self.limits = limits or CommandLimits()
        self._seq = SequenceTracker(self.cfg.max_sessions, self.cfg.max_seq_jump)
        self._holder: SenderKey | None = None
        self._holder_ns = 0
        self.last_command: Command | None = None
        self.last_accept_ns: int | None = None

    @property
    def lease_holder(self) -> int | None:
        """Session id of the offboard that last commanded (None before the first command)."""
        return None if self._holder is None else self._holder[1]

    @property
    def lease_identity(self) -> str | None:
        """Authenticated identity of the lease holder (None before a command or when plaintext)."""
        return None if self._holder is None else self._holder[0]

    def lease_live(self, now_ns: int) -> bool:
        """True while the holder's last accepted command is younger than the lease timeout."""
        return (
            self._holder is not None and now_ns - self._holder_ns < self.cfg.lease_timeout_s * 1e9
        )

    def accept(
        self, buf: bytes | bytearray | memoryview, now_ns: int, sender: str | None = None
    ) -> Command:
        """The accepted Command, or raise (and count) the ProtocolError that refuses it."""
        try:
            cmd = decode(buf, Command)
            if not self.limits.contains(LocomotionCommand(cmd.left_m, cmd.right_m, cmd.spine_rad)):
                lim = self.limits
                raise OutOfRange(
                    f"command ({cmd.left_m!r}, {cmd.right_m!r}, {cmd.spine_rad!r}) is outside "
                    f"strides [{lim.stride_min}, {lim.stride_max}] m, spine ±{lim.spine_max} rad"
                )
            session = cmd.header.session
            est = None if self._clock is None else self._clock(session)
            check_age(cmd.header, now_ns, self.cfg.max_age_s, self.cfg.max_future_s, est)
            key, holder = (sender, session), self._holder
            if holder is not None and key != holder and self.lease_live(now_ns):
                left = self.cfg.lease_timeout_s - (now_ns - self._holder_ns) / 1e9
                raise LeaseHeld(
                    f"{_who(session, sender)} refused: {_who(holder[1], holder[0])} "
                    f"holds the command lease for another {left:.3f} s unless it keeps commanding"
                )
            self._seq.check(cmd.header, sender)
        except ProtocolError as exc:
            self._count(exc)
            raise
        self._seq.commit(cmd.header, sender)
        self._holder = key
        self._holder_ns = now_ns
        self.last_command = cmd
        self.last_accept_ns = now_ns
        self.accepted += 1
        return cmd
