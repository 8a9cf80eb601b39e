"""Property tests of the codec: round-trip, canonical encoding, typed errors on any input."""

from __future__ import annotations

import contextlib
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from wire.protocol import (
    Command,
    Echo,
    EStop,
    EStopAction,
    Header,
    Heartbeat,
    LogState,
    MocapPose,
    Mode,
    PeerClock,
    ProtocolError,
    Role,
    State,
    TruncatedMessage,
    decode,
    encode,
)
from wire.protocol.codec import MAX_ECHOES, MAX_FAULTS, MAX_JOINTS

finite = st.floats(allow_nan=False, allow_infinity=False)
non_negative = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
u64 = st.integers(0, 2**64 - 1)


def text(max_bytes: int, min_size: int = 0) -> st.SearchStrategy[str]:
    return st.text(min_size=min_size, max_size=max_bytes // 4).filter(
        lambda s: min_size <= len(s.encode("utf-8")) <= max_bytes
    )


headers = st.builds(Header, st.integers(1, 2**64 - 1), u64, st.integers(0, 2**63 - 1))
commands = st.builds(Command, finite, finite, finite, st.sampled_from([0, 1]), headers)
i63 = st.integers(0, 2**63 - 1)
echo_lists = st.lists(
    st.builds(Echo, st.integers(1, 2**64 - 1), i63, i63),
    max_size=MAX_ECHOES,
    unique_by=lambda e: e.session,
)
heartbeats = st.builds(
    Heartbeat, st.sampled_from(list(Role)), non_negative, echo_lists.map(tuple), headers
)
clock_lists = st.lists(
    st.builds(
        PeerClock,
        st.integers(1, 2**64 - 1),
        finite,
        non_negative,
        non_negative,
        st.integers(0, 2**32 - 1),
    ),
    max_size=4,
    unique_by=lambda c: c.session,
)
estops = st.builds(EStop, st.sampled_from(list(EStopAction)), headers)


@st.composite
def unit_quaternions(draw: st.DrawFn) -> tuple[float, float, float, float]:
    q = draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda v: sum(x * x for x in v) > 1e-3))
    n = math.sqrt(sum(x * x for x in q))
    return tuple(x / n for x in q)  # type: ignore[return-value]


mocaps = st.builds(
    MocapPose,
    st.from_regex(r"[A-Za-z0-9_-]{1,64}", fullmatch=True),
    st.tuples(*[st.floats(-1000.0, 1000.0)] * 3),
    unit_quaternions(),
    st.integers(0, 2**63 - 1),
    st.booleans(),
    headers,
)


@st.composite
def states(draw: st.DrawFn) -> State:
    n = draw(st.integers(0, MAX_JOINTS))
    has_cmd = draw(st.booleans())
    return State(
        mode=draw(st.sampled_from(list(Mode))),
        mode_reason=draw(text(255)),
        last_cmd_seq=draw(u64) if has_cmd else None,
        last_cmd_age_s=draw(non_negative) if has_cmd else None,
        measured=tuple(draw(st.lists(finite, min_size=n, max_size=n))),
        applied=tuple(draw(st.lists(finite, min_size=n, max_size=n))),
        clamp_count=draw(u64),
        rejections=draw(st.dictionaries(text(32, 1), u64, max_size=8)),
        period_p50_s=draw(non_negative),
        period_p99_s=draw(non_negative),
        period_max_s=draw(non_negative),
        overruns=draw(u64),
        faults=tuple(draw(st.lists(text(255), max_size=MAX_FAULTS))),
        driver=draw(text(64)),
        sim_time_s=draw(st.none() | non_negative),
        armed=draw(st.booleans()),
        log_state=draw(st.sampled_from(list(LogState))),
        log_records=draw(u64),
        log_dropped=draw(u64),
        log_faults=draw(u64),
        clocks=tuple(draw(clock_lists)),
        header=draw(headers),
    )


messages = commands | heartbeats | estops | mocaps | states()


@settings(deadline=None)
@given(messages)
def test_any_valid_message_round_trips(msg: object) -> None:
    assert decode(encode(msg), type(msg)) == msg  # type: ignore[arg-type]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_arbitrary_bytes_raise_only_protocol_errors(buf: bytes) -> None:
    with contextlib.suppress(ProtocolError):
        decode(buf)


@settings(deadline=None)
@given(messages, st.data())
def test_any_truncation_is_reported_as_truncated(msg: object, data: st.DataObject) -> None:
    buf = encode(msg)  # type: ignore[arg-type]
    cut = data.draw(st.integers(0, len(buf) - 1))
    try:
        decode(buf[:cut])
    except TruncatedMessage:
        return
    raise AssertionError(f"a {type(msg).__name__} cut to {cut} of {len(buf)} bytes decoded")


@settings(max_examples=300, deadline=None)
@given(messages, st.data())
def test_corrupted_bytes_either_fail_typed_or_decode_canonically(
    msg: object, data: st.DataObject
) -> None:
    buf = bytearray(encode(msg))  # type: ignore[arg-type]
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(buf) - 1))
        buf[i] ^= 1 << data.draw(st.integers(0, 7))
    try:
        decoded = decode(bytes(buf))
    except ProtocolError:
        return
    # Anything accepted is a valid message whose encoding is exactly the bytes received.
    assert encode(decoded) == bytes(buf)
