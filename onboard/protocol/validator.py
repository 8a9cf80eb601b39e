"""Receive-side validation: sequence order and window, age and (for commands) limits and the lease.

Pure: the receiver's clock is the argument ``now_ns`` (wall clock, ns since the Unix epoch, the
same clock senders stamp with; hosts must be NTP-synced when they differ). An e-stop request is
the exception: once it decodes it is applied whatever its stamp or sequence (``EStopValidator``).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Generic, TypeVar

from hal.config import bounded
from onboard.locomotion.command import CommandLimits, LocomotionCommand
from onboard.protocol.codec import decode
from onboard.protocol.errors import (
    FromFuture,
    LeaseHeld,
    OutOfOrder,
    OutOfRange,
    ProtocolError,
    Replayed,
    SeqJump,
    Stale,
)
from onboard.protocol.messages import Command, EStop, EStopAction, Header

T = TypeVar("T")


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
        self._last: OrderedDict[int, int] = OrderedDict()
        self._max = max_sessions
        self._max_jump = max_jump

    def check(self, header: Header) -> None:
        """Raise Replayed / OutOfOrder / SeqJump unless ``header.seq`` is within
        (last, last + max_jump] for a known sender."""
        last = self._last.get(header.session)
        if last is None:
            return
        if header.seq == last:
            raise Replayed(f"seq {header.seq} from session {header.session:016x} already accepted")
        if header.seq < last:
            raise OutOfOrder(
                f"seq {header.seq} from session {header.session:016x} is below the last "
                f"accepted {last}"
            )
        if header.seq - last > self._max_jump:
            raise SeqJump(
                f"seq {header.seq} from session {header.session:016x} is {header.seq - last} "
                f"ahead of the last accepted {last}; at most {self._max_jump} (max_seq_jump)"
            )

    def commit(self, header: Header) -> None:
        """Record ``header`` as the sender's newest accepted message."""
        self._last[header.session] = header.seq
        self._last.move_to_end(header.session)
        while len(self._last) > self._max:
            self._last.popitem(last=False)

    def last(self, session: int) -> int | None:
        """The last accepted sequence number of ``session`` (None if unknown)."""
        return self._last.get(session)


def check_age(header: Header, now_ns: int, max_age_s: float, max_future_s: float) -> None:
    """Raise Stale if the message is older than ``max_age_s``, FromFuture if too far ahead."""
    age_ns = now_ns - header.stamp_ns
    if age_ns > max_age_s * 1e9:
        raise Stale(f"message is {age_ns / 1e9:.4f} s old; max age {max_age_s} s")
    if -age_ns > max_future_s * 1e9:
        raise FromFuture(
            f"message is stamped {-age_ns / 1e9:.4f} s ahead of this clock; max skew "
            f"{max_future_s} s (sync the hosts' clocks with NTP)"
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
    """

    def __init__(self, expected_type: type[T], cfg: ValidatorConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or ValidatorConfig()
        self.expected_type = expected_type
        self._seq = SequenceTracker(self.cfg.max_sessions, self.cfg.max_seq_jump)

    def accept(self, buf: bytes | bytearray | memoryview, now_ns: int) -> T:
        """The decoded message, or raise (and count) the ProtocolError that refuses it."""
        try:
            msg = decode(buf, self.expected_type)
            header: Header = msg.header  # type: ignore[attr-defined]
            self._check(header, now_ns)
        except ProtocolError as exc:
            self._count(exc)
            raise
        self._seq.commit(header)
        self.accepted += 1
        return msg

    def _check(self, header: Header, now_ns: int) -> None:
        check_age(header, now_ns, self.cfg.max_age_s, self.cfg.max_future_s)
        self._seq.check(header)


class EStopValidator(MessageValidator[EStop]):
    """Validates the e-stop key: an ESTOP that decodes is always accepted.

    Stopping must not depend on the sender's clock, sequence or session: an ESTOP whose age or
    sequence check fails is accepted anyway, and the failure is counted in ``overridden`` (by
    reason) and kept in ``last_override`` for the caller to log. Such an ESTOP does not move the
    session's sequence state. RESET and ARM pass every check like any other message.
    """

    def __init__(self, cfg: ValidatorConfig | None = None) -> None:
        super().__init__(EStop, cfg)
        self.overridden: dict[str, int] = {}
        self.last_override: ProtocolError | None = None

    def accept(self, buf: bytes | bytearray | memoryview, now_ns: int) -> EStop:
        """The accepted EStop, or raise (and count) the ProtocolError that refuses it."""
        self.last_override = None
        try:
            msg = decode(buf, EStop)
        except ProtocolError as exc:
            self._count(exc)
            raise
        if msg.action is not EStopAction.ESTOP:
            return super().accept(buf, now_ns)
        try:
            self._check(msg.header, now_ns)
        except ProtocolError as exc:
            self.overridden[exc.reason] = self.overridden.get(exc.reason, 0) + 1
            self.last_override = exc
        else:
            self._seq.commit(msg.header)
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

    def __init__(self, cfg: ValidatorConfig | None = None, limits: CommandLimits | None = None):
        super().__init__()
        self.cfg = cfg or ValidatorConfig()
        self.limits = limits or CommandLimits()
        self._seq = SequenceTracker(self.cfg.max_sessions, self.cfg.max_seq_jump)
        self._holder: int | None = None
        self._holder_ns = 0
        self.last_command: Command | None = None
        self.last_accept_ns: int | None = None

    @property
    def lease_holder(self) -> int | None:
        """Session id of the offboard that last commanded (None before the first command)."""
        return self._holder

    def lease_live(self, now_ns: int) -> bool:
        """True while the holder's last accepted command is younger than the lease timeout."""
        return (
            self._holder is not None and now_ns - self._holder_ns < self.cfg.lease_timeout_s * 1e9
        )

    def accept(self, buf: bytes | bytearray | memoryview, now_ns: int) -> Command:
        """The accepted Command, or raise (and count) the ProtocolError that refuses it."""
        try:
            cmd = decode(buf, Command)
            if not self.limits.contains(LocomotionCommand(cmd.left_m, cmd.right_m, cmd.spine_rad)):
                lim = self.limits
                raise OutOfRange(
                    f"command ({cmd.left_m!r}, {cmd.right_m!r}, {cmd.spine_rad!r}) is outside "
                    f"strides [{lim.stride_min}, {lim.stride_max}] m, spine ±{lim.spine_max} rad"
                )
            check_age(cmd.header, now_ns, self.cfg.max_age_s, self.cfg.max_future_s)
            session = cmd.header.session
            if session != self._holder and self.lease_live(now_ns):
                left = self.cfg.lease_timeout_s - (now_ns - self._holder_ns) / 1e9
                raise LeaseHeld(
                    f"session {session:016x} refused: session {self._holder:016x} holds the "
                    f"command lease for another {left:.3f} s unless it keeps commanding"
                )
            self._seq.check(cmd.header)
        except ProtocolError as exc:
            self._count(exc)
            raise
        self._seq.commit(cmd.header)
        self._holder = session
        self._holder_ns = now_ns
        self.last_command = cmd
        self.last_accept_ns = now_ns
        self.accepted += 1
        return cmd
