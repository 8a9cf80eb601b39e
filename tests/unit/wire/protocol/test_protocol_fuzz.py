"""The command validator under fire: >= 10^4 hostile byte strings, none accepted unless valid.

Each case is built by a mutation whose outcome is known (valid, random, truncated, bad magic,
wrong version, wrong type, NaN/inf, out of range, reserved flag, replayed, stale, from the future,
another session while the lease is held). A reference model tracks time and the lease.
"""

from __future__ import annotations

import math
import random
import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from wire.command import CommandLimits
from wire.protocol import (
    MAGIC,
    Command,
    CommandValidator,
    ProtocolError,
    Sender,
    ValidatorConfig,
    encode,
)
from wire.protocol.codec import HEADER_SIZE

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
CFG = ValidatorConfig(max_age_s=0.1, max_future_s=0.05, lease_timeout_s=0.5)
LIMITS = CommandLimits()

KINDS = (
    "valid", "random", "truncated", "magic", "version", "type", "non_finite", "out_of_range",
    "flags", "replayed", "stale", "future", "lease",
)  # fmt: skip
# Where a kind has exactly one possible reason; others are only required to be rejected.
EXPECTED_REASON = {
    "truncated": "truncated",
    "magic": "magic",
    "version": "version",
    "type": "type",
    "non_finite": "non_finite",
    "out_of_range": "out_of_range",
    "flags": "out_of_range",
    "stale": "stale",
    "future": "future",
    "lease": "lease",
}


class Harness:
    """Feeds cases to one validator and checks each outcome against the model."""

    def __init__(self) -> None:
        self.v = CommandValidator(CFG, LIMITS)
        self.holder = Sender(0xA11CE)
        self.intruder = Sender(0xB0B)
        self.now = T0
        self.last_valid_ns: int | None = None
        self.accepted_bufs: list[bytes] = []
        self.expected_accepts = 0
        self.expected_rejects = 0
        self.last_seq = 0

    def valid_command(self, rng: random.Random) -> Command:
        return Command(
            rng.uniform(LIMITS.stride_min, LIMITS.stride_max),
            rng.uniform(LIMITS.stride_min, LIMITS.stride_max),
            rng.uniform(-LIMITS.spine_max, LIMITS.spine_max),
            rng.choice((0, 1)),
        )

    def fresh(self, rng: random.Random, sender: Sender | None = None) -> bytes:
        stamp = self.now - rng.randrange(0, 50 * MS)
        return (sender or self.holder).seal(self.valid_command(rng), stamp)

    def build(self, kind: str, rng: random.Random) -> bytes:
        if kind in ("valid", "lease"):
            if kind == "lease" and self.last_valid_ns is None:
                kind = "valid"  # no lease yet: the model would accept an intruder
            return self.fresh(rng, self.intruder if kind == "lease" else None)
        if kind == "random":
            buf = rng.randbytes(rng.randrange(0, 120))
            return buf if not buf.startswith(MAGIC) else b"X" + buf[1:]
        if kind == "truncated":
            buf = self.fresh(rng)
            return buf[: rng.randrange(0, len(buf))]
        if kind in ("magic", "version", "type"):
            buf = bytearray(self.fresh(rng))
            if kind == "magic":
                buf[rng.randrange(4)] ^= 1 << rng.randrange(8)
            elif kind == "version":
                buf[4] = rng.choice([0, 1, 3, 255])
            else:
                buf[5] = rng.choice([2, 3, 4, 5, 0, 77])
            return bytes(buf)
        if kind in ("non_finite", "out_of_range", "flags"):
            buf = bytearray(self.fresh(rng))
            field = HEADER_SIZE + 8 * rng.randrange(3)
            if kind == "non_finite":
                struct.pack_into("<d", buf, field, rng.choice([math.nan, math.inf, -math.inf]))
            elif kind == "out_of_range":
                bound = 0.3 if field == HEADER_SIZE + 16 else 0.08
                struct.pack_into(
                    "<d", buf, field, rng.choice([-1, 1]) * rng.uniform(bound * 1.01, 1e6)
                )
            else:
                # A reserved bit, or an unknown stop cause (bits 8-15 hold codes 0-9).
                if rng.random() < 0.5:
                    flags = 1 | (1 << rng.choice([*range(1, 8), *range(16, 32)]))
                else:
                    flags = 1 | (rng.randrange(10, 256) << 8)
                struct.pack_into("<I", buf, HEADER_SIZE + 24, flags)
            return bytes(buf)
        if kind == "replayed":
            if not self.accepted_bufs:
                return b""
            return rng.choice(self.accepted_bufs[-20:])
        if kind == "stale":
            return self.holder.seal(
                self.valid_command(rng), self.now - rng.randrange(101, 10_000) * MS
            )
        if kind == "future":
            return self.holder.seal(
                self.valid_command(rng), self.now + rng.randrange(51, 10_000) * MS
            )
        raise ValueError(kind)

    def feed(self, kind: str, rng: random.Random) -> None:
        self.now += rng.randrange(0, 3 * MS)
        lease_live = self.last_valid_ns is not None and self.now - self.last_valid_ns < 500 * MS
        if kind == "lease" and not lease_live:
            # The holder went quiet, so an intruder may take over; keep the model simple.
            kind = "valid"
        buf = self.build(kind, rng)
        try:
            got = self.v.accept(buf, self.now)
        except ProtocolError as exc:
            assert kind != "valid", f"valid command refused: {exc}"
            expected = EXPECTED_REASON.get(kind)
            assert expected is None or exc.reason == expected, (kind, exc)
            self.expected_rejects += 1
            return
        assert kind == "valid", f"{kind} case accepted: {buf.hex()}"
        assert got.header.session == self.holder.session
        assert got.header.seq > self.last_seq
        assert LIMITS.contains(got.to_locomotion())
        self.last_seq = got.header.seq
        self.last_valid_ns = self.now
        self.accepted_bufs.append(buf)
        self.expected_accepts += 1

    def check_counters(self) -> None:
        assert self.v.accepted == self.expected_accepts
        assert self.v.rejected == sum(self.v.rejections.values()) == self.expected_rejects


def test_twenty_thousand_seeded_hostile_cases() -> None:
    rng = random.Random(20240604)
    h = Harness()
    weights = [4] + [1] * (len(KINDS) - 1)
    for kind in rng.choices(KINDS, weights, k=20_000):
        h.feed(kind, rng)
    h.check_counters()
    assert h.expected_accepts > 1000
    assert set(h.v.rejections) == set(EXPECTED_REASON.values()) | {"replayed", "out_of_order"}


@settings(max_examples=100, deadline=None)
@given(st.lists(st.sampled_from(KINDS), min_size=100, max_size=120), st.integers(0, 2**32))
def test_any_mix_of_hostile_cases_is_rejected_and_counted(kinds: list[str], seed: int) -> None:
    # 100 examples x >= 100 cases: >= 10^4 messages per run.
    rng = random.Random(seed)
    h = Harness()
    h.feed("valid", rng)
    for kind in kinds:
        h.feed(kind, rng)
    h.check_counters()


@settings(max_examples=2000, deadline=None)
@given(st.binary(min_size=0, max_size=100))
def test_random_bytes_after_the_magic_are_rejected_and_counted(tail: bytes) -> None:
    v = CommandValidator(CFG, LIMITS)
    try:
        got = v.accept(MAGIC + tail, T0)
    except ProtocolError:
        assert (v.accepted, v.rejected) == (0, 1)
        return
    # Only a byte string that is exactly a valid, fresh, in-range command may pass.
    assert encode(got) == MAGIC + tail
    assert LIMITS.contains(got.to_locomotion())
