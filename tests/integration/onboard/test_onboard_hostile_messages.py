"""10^4 hostile messages over zenoh into the running onboard loop: none applied, all counted.

A valid offboard keeps commanding while a second publisher interleaves random, truncated,
wrong-version, NaN/inf, out-of-range, reserved-flag, replayed, stale, future and other-session
messages. The loop ticks between batches; every joint target stays inside its limits.
"""

from __future__ import annotations

import math
import random
import struct
import time

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.integration.onboard.conftest import wait_until
from wire.protocol import MAGIC, Command, Mode, Sender

HEADER = struct.Struct("<4sBBHQQq")
COMMAND = struct.Struct("<dddI")
N_HOSTILE = 10_000
BATCH = 25


def _raw(session: int, seq: int, stamp: int, vals: tuple[float, float, float], flags: int = 0,
         version: int = 2) -> bytes:  # fmt: skip
    return HEADER.pack(MAGIC, version, 1, COMMAND.size, session, seq, stamp) + COMMAND.pack(
        *vals, flags
    )


def hostile(rng: random.Random, recent_valid: list[bytes], intruder: Sender) -> bytes:
    """One message the onboard must refuse."""
    now = time.time_ns()
    good = (0.03, 0.03, 0.0)
    kind = rng.randrange(11)
    session, seq = rng.getrandbits(63) | 1, rng.randrange(1, 1 << 40)
    if kind == 0:
        return rng.randbytes(rng.randrange(0, 120))
    if kind == 1:
        buf = _raw(session, seq, now, good)
        return buf[: rng.randrange(0, len(buf))]
    if kind == 2:
        return b"SLMX" + _raw(session, seq, now, good)[4:]
    if kind == 3:
        return _raw(session, seq, now, good, version=rng.choice([0, 2, 255]))
    if kind == 4:
        vals = list(good)
        vals[rng.randrange(3)] = rng.choice([math.nan, math.inf, -math.inf])
        return _raw(session, seq, now, tuple(vals))  # type: ignore[arg-type]
    if kind == 5:
        big = rng.choice([1.0, -1.0]) * rng.uniform(0.081, 1e6)
        vals = list(good)
        vals[rng.randrange(3)] = big
        return _raw(session, seq, now, tuple(vals))  # type: ignore[arg-type]
    if kind == 6:
        return _raw(session, seq, now, good, flags=1 << rng.randrange(1, 32))
    if kind == 7 and recent_valid:
        return rng.choice(recent_valid)  # replayed or out of order
    if kind == 8:
        return _raw(session, seq, now - rng.randrange(200_000_000, 10**12), good)  # stale
    if kind == 9:
        return _raw(session, seq, now + rng.randrange(100_000_000, 10**12), good)  # future
    # another session while the valid offboard holds the lease
    return intruder.seal(Command(*good), now)


def _limits_ok(svc) -> bool:
    q = np.array(svc.state().applied)
    return bool(np.all(q >= svc.robot.lower - 1e-9) and np.all(q <= svc.robot.upper + 1e-9))


def test_ten_thousand_hostile_messages_are_refused_counted_and_never_applied(harness) -> None:
    h = harness()
    svc = h.svc
    rng = random.Random(1234)
    intruder = Sender()
    valid: list[bytes] = []
    sent_valid = sent_hostile = 0
    valid_seqs: set[int] = set()
    while sent_hostile < N_HOSTILE:
        buf = h.sender.seal(Command(0.03, 0.03, 0.0), time.time_ns())
        valid_seqs.add(h.sender.seq)
        valid = [*valid[-5:], buf]
        batch = [buf] + [hostile(rng, valid[:-1], intruder) for _ in range(BATCH)]
        target = svc.command_validator.accepted + svc.command_validator.rejected + len(batch)
        for b in batch:
            h.publish_cmd(b)
        assert wait_until(
            lambda t=target: svc.command_validator.accepted + svc.command_validator.rejected >= t
        ), "messages were lost on loopback"
        sent_valid += 1
        sent_hostile += BATCH
        h.tick(2)
        assert svc.state().last_cmd_seq in valid_seqs
        assert _limits_ok(svc)
    assert svc.command_validator.accepted == sent_valid
    assert sum(svc.rejections().values()) == sent_hostile
    assert svc.modes.mode is Mode.WALK  # the valid offboard kept walking through it all
    applied = svc.controller.status.applied
    assert applied.left <= 0.03 + 1e-12 and applied.right <= 0.03 + 1e-12


def test_arbitrary_bytes_on_every_key_are_counted_and_leave_it_standing(harness) -> None:
    h = harness()
    svc = h.svc

    @settings(max_examples=60, deadline=None)
    @given(payloads=st.lists(st.binary(min_size=0, max_size=200), min_size=1, max_size=20))
    def check(payloads: list[bytes]) -> None:
        before = sum(svc.rejections().values())
        for i, p in enumerate(payloads):
            h.send_raw(p, ("cmd", "estop", "heartbeat")[i % 3])
        h.tick(2)
        assert sum(svc.rejections().values()) == before + len(payloads)
        assert svc.modes.mode is Mode.STAND
        assert _limits_ok(svc)

    check()
