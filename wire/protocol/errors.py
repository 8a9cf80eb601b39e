"""Typed protocol errors: one class per rejection reason, each with a short ``reason`` code."""

# The names are the reasons (TruncatedMessage, BadMagic, ...); an Error suffix would only add noise.
# ruff: noqa: N818

from __future__ import annotations


class ProtocolError(ValueError):
    """A received message was refused; ``reason`` is a stable code for rejection counters."""

    reason = "protocol"

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(f"{self.reason}: {problem}")


class TooLarge(ProtocolError):
    """The buffer is longer than the largest message the protocol allows."""

    reason = "too_large"


class TruncatedMessage(ProtocolError):
    """The buffer ends before the header, the declared payload or a variable-length part."""

    reason = "truncated"


class Malformed(ProtocolError):
    """The bytes do not parse: trailing bytes, bad UTF-8, a length field that disagrees."""

    reason = "malformed"


class BadMagic(ProtocolError):
    """The first four bytes are not the protocol magic (not one of our messages)."""

    reason = "magic"


class WrongVersion(ProtocolError):
    """The sender speaks another protocol version (upgrade both sides together)."""

    reason = "version"


class WrongType(ProtocolError):
    """The message type is unknown or not the one expected on this key expression."""

    reason = "type"


class NonFinite(ProtocolError):
    """A float field is NaN or infinite."""

    reason = "non_finite"


class OutOfRange(ProtocolError):
    """A field is outside its allowed range (command limits, enum values, reserved bits)."""

    reason = "out_of_range"


class Replayed(ProtocolError):
    """The sequence number equals the last accepted one from this sender (a duplicate)."""

    reason = "replayed"


class OutOfOrder(ProtocolError):
    """The sequence number is lower than the last accepted one from this sender."""

    reason = "out_of_order"


class SeqJump(ProtocolError):
    """The sequence number is further ahead of the sender's last one than the allowed window."""

    reason = "seq_jump"


class Stale(ProtocolError):
    """The message is older than the allowed age (or the sender's clock is far behind)."""

    reason = "stale"


class FromFuture(ProtocolError):
    """The send timestamp is ahead of the receiver's clock by more than the allowed skew."""

    reason = "future"


class LeaseHeld(ProtocolError):
    """Another offboard session holds the command lease and is still live."""

    reason = "lease"


class NotPermitted(ProtocolError):
    """The authenticated sender's role may not send this (a secure link only)."""

    reason = "permission"


#: Every rejection reason code, in a stable order (for counters and docs).
REASONS: tuple[str, ...] = tuple(
    cls.reason
    for cls in (
        TooLarge,
        TruncatedMessage,
        Malformed,
        BadMagic,
        WrongVersion,
        WrongType,
        NonFinite,
        OutOfRange,
        Replayed,
        OutOfOrder,
        SeqJump,
        Stale,
        FromFuture,
        LeaseHeld,
        NotPermitted,
    )
)
