"""The binary codec: round-trips, the header layout and one test per rejection reason."""

from __future__ import annotations

import dataclasses
import math
import struct

import pytest

from wire.protocol import (
    HEADER_SIZE,
    MAGIC,
    MAX_MESSAGE_BYTES,
    PROTOCOL_VERSION,
    REASONS,
    BadMagic,
    Command,
    Echo,
    EStop,
    EStopAction,
    Header,
    Heartbeat,
    LogState,
    Malformed,
    MocapPose,
    Mode,
    MsgType,
    NonFinite,
    OutOfRange,
    PeerClock,
    ProtocolError,
    Role,
    State,
    StopCause,
    TooLarge,
    TruncatedMessage,
    WrongType,
    WrongVersion,
    decode,
    decode_header,
    encode,
    stop_flags,
)
from wire.protocol.clock_offset import exchange
from wire.protocol.codec import (
    HEADER,
    MAX_CLOCKS,
    MAX_DRIVER_BYTES,
    MAX_ECHOES,
    MAX_FAULT_BYTES,
    MAX_FAULTS,
    MAX_JOINTS,
    MAX_REASON_BYTES,
    MAX_REJECTION_CODE_BYTES,
    MAX_REJECTION_KINDS,
)

H = Header(session=0x0123456789ABCDEF, seq=42, stamp_ns=1_700_000_000_123_456_789)


def state(**changes: object) -> State:
    base = State(
        mode=Mode.WALK,
        mode_reason="fresh command",
        last_cmd_seq=41,
        last_cmd_age_s=0.004,
        measured=tuple(0.01 * i for i in range(19)),
        applied=tuple(-0.01 * i for i in range(19)),
        clamp_count=3,
        rejections={"stale": 2, "lease": 1},
        period_p50_s=0.005,
        period_p99_s=0.0061,
        period_max_s=0.012,
        overruns=1,
        faults=("LF_knee: overload",),
        driver="mujoco",
        sim_time_s=12.5,
        armed=True,
        log_state=LogState.FAILED,
        log_records=1234,
        log_dropped=5,
        log_faults=1,
        clocks=(PeerClock(0xABC, -3.0001, 0.0002, 0.0004, 1),),
        header=H,
    )
    return dataclasses.replace(base, **changes)


EXAMPLES = [
    Command(0.05, 0.04, -0.1, 0, H),
    Command(0.0, 0.0, 0.0, 1, H),
    state(),
    state(last_cmd_seq=None, last_cmd_age_s=None, sim_time_s=None, faults=(), rejections={}),
    Heartbeat(Role.ONBOARD, 3.25, header=H),
    Heartbeat(Role.OFFBOARD, 0.0, header=H),
    Heartbeat(Role.OPERATOR, 1.5, (Echo(5, 10, 20), Echo(6, 0, 2**63 - 1)), H),
    EStop(EStopAction.ESTOP, H),
    EStop(EStopAction.RESET, H),
    MocapPose("trunk", (1.0, -2.0, 0.05), (1.0, 0.0, 0.0, 0.0), 1_700_000_000_000_000_000, True, H),
    MocapPose("trunk", (0.0, 0.0, 0.0), (0.7071068, 0.0, 0.0, 0.7071068), 5, False, H),
]


def raw(
    msg_type: int,
    payload: bytes,
    *,
    magic: bytes = MAGIC,
    version: int = PROTOCOL_VERSION,
    length: int | None = None,
    session: int = 7,
    seq: int = 1,
    stamp: int = 0,
) -> bytes:
    n = len(payload) if length is None else length
    return HEADER.pack(magic, version, msg_type, n, session, seq, stamp) + payload


def command_bytes(
    left: float = 0.0, right: float = 0.0, spine: float = 0.0, flags: int = 0
) -> bytes:
    return raw(MsgType.COMMAND, struct.pack("<dddI", left, right, spine, flags))


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(msg: object) -> None:
    assert decode(encode(msg)) == msg  # type: ignore[arg-type]
    assert decode(encode(msg), type(msg)) == msg  # type: ignore[arg-type]


def test_header_is_32_bytes_magic_version_type_length_session_seq_stamp() -> None:
    buf = encode(Command(0.05, 0.04, -0.1, 0, H))
    assert HEADER_SIZE == 32
    assert buf[:4] == b"SLMD"
    assert buf[4] == PROTOCOL_VERSION == 2
    assert buf[5] == MsgType.COMMAND
    assert struct.unpack_from("<H", buf, 6)[0] == len(buf) - 32 == 28
    assert struct.unpack_from("<QQq", buf, 8) == (H.session, H.seq, H.stamp_ns)


def test_worked_example_in_docs_matches_encoder() -> None:
    # The byte example of docs/protocol.md: keep both in step.
    msg = Command(0.05, 0.04, -0.1, 0, Header(0x0123456789ABCDEF, 42, 1_700_000_000_123_456_789))
    assert encode(msg).hex(" ") == (
        "53 4c 4d 44 02 01 1c 00 ef cd ab 89 67 45 23 01 2a 00 00 00 00 00 00 00 "
        "15 cd 85 3d fe 9c 97 17 9a 99 99 99 99 99 a9 3f 7b 14 ae 47 e1 7a a4 3f "
        "9a 99 99 99 99 99 b9 bf 00 00 00 00"
    )


def test_command_is_60_bytes_on_the_wire() -> None:
    assert len(encode(Command(0.0, 0.0, 0.0, 0, H))) == 60


def test_decode_accepts_bytearray_and_memoryview() -> None:
    buf = encode(EXAMPLES[0])
    assert decode(bytearray(buf), Command) == EXAMPLES[0]
    assert decode(memoryview(buf), Command) == EXAMPLES[0]


def test_stop_flag_maps_to_the_standing_command() -> None:
    cmd = Command(0.05, 0.05, 0.2, 1, H)
    assert cmd.stop
    assert cmd.to_locomotion().is_stop
    assert Command(0.05, 0.04, 0.2).to_locomotion().left == 0.05


def test_reason_codes_are_unique() -> None:
    assert len(set(REASONS)) == len(REASONS)


def test_largest_state_fits_in_the_size_limit() -> None:
    big = state(
        measured=(0.0,) * MAX_JOINTS,
        applied=(0.0,) * MAX_JOINTS,
        mode_reason="r" * MAX_REASON_BYTES,
        driver="d" * MAX_DRIVER_BYTES,
        rejections={f"{i:0{MAX_REJECTION_CODE_BYTES}d}": i for i in range(MAX_REJECTION_KINDS)},
        faults=("f" * MAX_FAULT_BYTES,) * MAX_FAULTS,
        clocks=tuple(PeerClock(i + 1, 1.0, 0.0, 0.0) for i in range(MAX_CLOCKS)),
    )
    buf = encode(big)
    assert len(buf) <= MAX_MESSAGE_BYTES
    assert decode(buf, State) == big


# -- rejection reasons --------------------------------------------------------------------


def rejects(
    buf: bytes, error: type[ProtocolError], text: str, expected: type | None = None
) -> None:
    with pytest.raises(error) as info:
        decode(buf, expected)
    assert info.value.reason == error.reason
    assert text in str(info.value)
    assert str(info.value).startswith(f"{error.reason}: ")


def test_too_large_buffer_is_refused_before_parsing() -> None:
    rejects(b"\0" * (MAX_MESSAGE_BYTES + 1), TooLarge, "max 8192")


@pytest.mark.parametrize("n", [0, 1, 31])
def test_buffer_shorter_than_header_is_truncated(n: int) -> None:
    rejects(encode(EXAMPLES[0])[:n], TruncatedMessage, "the header alone is 32")


def test_payload_shorter_than_declared_is_truncated() -> None:
    rejects(encode(EXAMPLES[0])[:-1], TruncatedMessage, "declares 28 payload bytes; 27 present")


def test_command_payload_shorter_than_its_layout_is_truncated() -> None:
    rejects(raw(MsgType.COMMAND, b"\0" * 20), TruncatedMessage, "needs 28")


def test_state_cut_inside_a_string_is_truncated() -> None:
    payload = encode(state())[HEADER_SIZE:]
    rejects(raw(MsgType.STATE, payload[:-5]), TruncatedMessage, "inside state")


def test_bytes_after_the_declared_payload_are_malformed() -> None:
    rejects(encode(EXAMPLES[0]) + b"\0", Malformed, "1 bytes after the declared payload")


def test_command_payload_longer_than_its_layout_is_malformed() -> None:
    rejects(raw(MsgType.COMMAND, b"\0" * 29), Malformed, "must be exactly 28")


def test_invalid_utf8_text_is_malformed() -> None:
    payload = bytearray(
        encode(MocapPose("trunk", (0, 0, 0), (1, 0, 0, 0), 0, True, H))[HEADER_SIZE:]
    )
    payload[-1] = 0xFF
    rejects(raw(MsgType.MOCAP_POSE, bytes(payload)), Malformed, "not valid UTF-8")


def test_state_without_command_but_with_a_seq_is_malformed() -> None:
    payload = bytearray(encode(state(last_cmd_seq=None, last_cmd_age_s=None))[HEADER_SIZE:])
    struct.pack_into("<Q", payload, 4, 5)
    rejects(raw(MsgType.STATE, bytes(payload)), Malformed, "has_cmd is 0")


def test_duplicate_rejection_code_in_state_is_malformed() -> None:
    payload = encode(state(rejections={"stale": 1}, faults=()))[HEADER_SIZE:]
    # rewrite the rejection table as two "stale" entries
    entry = b"\x05stale" + struct.pack("<Q", 1)
    head, _ = payload.split(b"\x01" + entry)
    rejects(
        raw(MsgType.STATE, head + b"\x02" + entry + entry + b"\x00"), Malformed, "appears twice"
    )


def test_wrong_magic_is_refused() -> None:
    rejects(b"XXXX" + encode(EXAMPLES[0])[4:], BadMagic, "expected b'SLMD'")


@pytest.mark.parametrize("version", [0, 1, 3, 255])
def test_other_protocol_versions_are_refused(version: int) -> None:
    buf = bytearray(encode(EXAMPLES[0]))
    buf[4] = version
    rejects(bytes(buf), WrongVersion, f"protocol version {version}; this build speaks 2")


def test_unknown_message_type_is_refused() -> None:
    rejects(raw(99, b""), WrongType, "unknown message type 99")


def test_message_of_another_type_than_expected_is_refused() -> None:
    rejects(encode(EXAMPLES[7]), WrongType, "got a EStop message; expected Command", Command)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", [0, 1, 2])
def test_non_finite_command_fields_are_refused(bad: float, field: int) -> None:
    values = [0.0, 0.0, 0.0]
    values[field] = bad
    rejects(command_bytes(*values), NonFinite, "must be finite")


def test_non_finite_joint_position_in_state_is_refused() -> None:
    measured = list(state().measured)
    measured[7] = math.nan
    payload = bytearray(encode(state())[HEADER_SIZE:])
    struct.pack_into("<d", payload, 94 + 8 * 7, math.nan)
    rejects(raw(MsgType.STATE, bytes(payload)), NonFinite, "state.measured")


def test_reserved_command_flag_bits_are_out_of_range() -> None:
    rejects(command_bytes(flags=0b10), OutOfRange, "reserved bits")


def test_unknown_enum_values_are_out_of_range() -> None:
    rejects(raw(MsgType.ESTOP, b"\x07"), OutOfRange, "estop.action is 7")
    rejects(
        raw(MsgType.HEARTBEAT, struct.pack("<BdB", 9, 1.0, 0)), OutOfRange, "heartbeat.role is 9"
    )
    payload = bytearray(encode(state())[HEADER_SIZE:])
    payload[0] = 17
    rejects(raw(MsgType.STATE, bytes(payload)), OutOfRange, "state.mode is 17")


def test_negative_uptime_is_out_of_range() -> None:
    rejects(raw(MsgType.HEARTBEAT, struct.pack("<BdB", 1, -1.0, 0)), OutOfRange, "must be >= 0")


def test_non_unit_quaternion_is_out_of_range() -> None:
    payload = struct.pack("<3d4dqBB", 0, 0, 0, 0.5, 0, 0, 0, 0, 1, 5) + b"trunk"
    rejects(raw(MsgType.MOCAP_POSE, payload), OutOfRange, "quaternion norm is 0.5")


def test_session_zero_is_out_of_range() -> None:
    buf = command_bytes()
    rejects(buf[:8] + b"\0" * 8 + buf[16:], OutOfRange, "session 0 is reserved")


def test_negative_send_time_is_out_of_range() -> None:
    buf = raw(MsgType.COMMAND, struct.pack("<dddI", 0, 0, 0, 0), stamp=-1)
    rejects(buf, OutOfRange, "header.stamp_ns is -1")


def test_decode_header_returns_type_and_header() -> None:
    msg_type, header, payload = decode_header(encode(EXAMPLES[4]))
    assert (msg_type, header, len(payload)) == (MsgType.HEARTBEAT, H, 10)


# -- the encoder refuses what a receiver would --------------------------------------------


def test_encoder_refuses_non_finite_values() -> None:
    with pytest.raises(NonFinite):
        encode(Command(math.nan, 0.0, 0.0, 0, H))


def test_encoder_refuses_too_long_text() -> None:
    with pytest.raises(OutOfRange, match=r"state\.driver is 65 bytes"):
        encode(state(driver="x" * 65))


def test_encoder_refuses_mismatched_joint_counts() -> None:
    with pytest.raises(OutOfRange, match="same count"):
        encode(state(applied=(0.0,) * 18))


def test_encoder_refuses_half_set_command_fields() -> None:
    with pytest.raises(OutOfRange, match="both be set or both None"):
        encode(state(last_cmd_seq=None))


def test_encoder_refuses_session_zero() -> None:
    with pytest.raises(OutOfRange, match="session 0"):
        encode(Command(0.0, 0.0, 0.0))


def test_encoder_refuses_non_messages() -> None:
    with pytest.raises(WrongType, match="not a protocol message"):
        encode(H)  # type: ignore[arg-type]


# -- heartbeat echoes and the clock fields of State ---------------------------------------


def test_heartbeat_is_role_uptime_echo_count_then_24_byte_echoes() -> None:
    hb = Heartbeat(Role.OFFBOARD, 2.5, (Echo(0x11, 100, 200), Echo(0x22, 300, 400)), H)
    payload = encode(hb)[HEADER_SIZE:]
    assert payload == struct.pack("<BdB", 2, 2.5, 2) + struct.pack(
        "<QqqQqq", 0x11, 100, 200, 0x22, 300, 400
    )


def test_heartbeat_with_more_echoes_than_declared_is_malformed() -> None:
    payload = struct.pack("<BdB", 1, 1.0, 1) + struct.pack("<Qqq", 5, 1, 2) * 2
    rejects(raw(MsgType.HEARTBEAT, payload), Malformed, "trailing bytes")


def test_heartbeat_cut_inside_an_echo_is_truncated() -> None:
    payload = struct.pack("<BdB", 1, 1.0, 2) + struct.pack("<Qqq", 5, 1, 2)
    rejects(raw(MsgType.HEARTBEAT, payload), TruncatedMessage, "heartbeat echoes")


def test_heartbeat_with_too_many_echoes_is_out_of_range() -> None:
    n = MAX_ECHOES + 1
    payload = struct.pack("<BdB", 1, 1.0, n) + b"".join(
        struct.pack("<Qqq", i + 1, 1, 2) for i in range(n)
    )
    rejects(raw(MsgType.HEARTBEAT, payload), OutOfRange, f"at most {MAX_ECHOES}")


def test_heartbeat_echoing_session_zero_or_a_negative_stamp_is_out_of_range() -> None:
    zero = struct.pack("<BdB", 1, 1.0, 1) + struct.pack("<Qqq", 0, 1, 2)
    rejects(raw(MsgType.HEARTBEAT, zero), OutOfRange, "echo.session is 0")
    negative = struct.pack("<BdB", 1, 1.0, 1) + struct.pack("<Qqq", 3, -1, 2)
    rejects(raw(MsgType.HEARTBEAT, negative), OutOfRange, "echo.t1_ns is -1")


def test_heartbeat_echoing_one_session_twice_is_out_of_range() -> None:
    payload = struct.pack("<BdB", 1, 1.0, 2) + struct.pack("<Qqq", 3, 1, 2) * 2
    rejects(raw(MsgType.HEARTBEAT, payload), OutOfRange, "twice")


def test_state_armed_flag_other_than_0_or_1_is_out_of_range() -> None:
    payload = bytearray(encode(state())[HEADER_SIZE:])
    payload[68] = 2
    rejects(raw(MsgType.STATE, bytes(payload)), OutOfRange, "state.armed is 2")


def test_state_unknown_log_state_is_out_of_range() -> None:
    payload = bytearray(encode(state())[HEADER_SIZE:])
    payload[69] = 3
    rejects(raw(MsgType.STATE, bytes(payload)), OutOfRange, "state.log_state is 3")


def test_state_clock_entries_follow_the_faults() -> None:
    s = state(faults=(), clocks=(PeerClock(7, -3.0, 0.001, 0.002, 4),))
    payload = encode(s)[HEADER_SIZE:]
    assert payload.endswith(b"\x00" + b"\x01" + struct.pack("<QdddI", 7, -3.0, 0.001, 0.002, 4))


def test_state_with_too_many_clock_entries_is_out_of_range() -> None:
    payload = bytearray(encode(state(clocks=()))[HEADER_SIZE:])
    payload[-1] = MAX_CLOCKS + 1
    payload += struct.pack("<QdddI", 1, 0.0, 0.0, 0.0, 0) * (MAX_CLOCKS + 1)
    rejects(raw(MsgType.STATE, bytes(payload)), OutOfRange, f"at most {MAX_CLOCKS}")


def test_worked_heartbeat_example_in_docs_matches_encoder() -> None:
    # The Heartbeat example of docs/protocol.md, and the clock exchange computed from it.
    t1, t2, t3, t4 = (
        1_700_000_000_000_000_000,
        1_700_000_003_000_250_000,
        1_700_000_003_000_900_000,
        1_700_000_000_001_150_000,
    )
    msg = Heartbeat(
        Role.OFFBOARD, 12.5, (Echo(0x1122334455667788, t1, t2),), Header(0x0123456789ABCDEF, 7, t3)
    )
    assert encode(msg).hex(" ") == (
        "53 4c 4d 44 02 03 22 00 ef cd ab 89 67 45 23 01 07 00 00 00 00 00 00 00 "
        "a0 19 08 e9 fe 9c 97 17 02 00 00 00 00 00 00 29 40 01 88 77 66 55 44 33 "
        "22 11 00 00 2a 36 fe 9c 97 17 90 2e fe e8 fe 9c 97 17"
    )
    assert exchange(t1, t2, t3, t4) == (3_000_000_000, 500_000)


def test_a_stop_cause_round_trips_in_the_command_flags() -> None:
    cmd = Command(0.0, 0.0, 0.0, stop_flags(StopCause.MOCAP_FROZEN), Header(1, 1, 0))
    back = decode(encode(cmd), Command)
    assert back.stop and back.stop_cause is StopCause.MOCAP_FROZEN
    assert back.flags == 1 | (5 << 8)  # docs/protocol.md: bits 8-15, code 5


def test_a_stop_cause_without_stop_is_out_of_range() -> None:
    rejects(command_bytes(flags=5 << 8), OutOfRange, "stop cause without STOP")


def test_an_unknown_stop_cause_is_out_of_range() -> None:
    rejects(command_bytes(flags=1 | (200 << 8)), OutOfRange, "stop cause 200 is unknown")
