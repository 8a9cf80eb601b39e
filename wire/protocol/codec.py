"""Binary codec: ``encode(msg) -> bytes`` and ``decode(buf, expected_type) -> msg``.

Little-endian ``struct`` layouts (``docs/protocol.md``): a 32-byte header, then a fixed-size
payload, then explicit-length variable parts. Decoding checks size, magic, version, type,
lengths, finiteness and ranges and raises one :class:`~wire.protocol.errors.ProtocolError`
subclass per reason. Encoding applies the same value checks, so nothing a receiver would refuse
is sent.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, TypeVar, overload

from wire.protocol.errors import (
    BadMagic,
    Malformed,
    NonFinite,
    OutOfRange,
    TooLarge,
    TruncatedMessage,
    WrongType,
    WrongVersion,
)
from wire.protocol.messages import (
    FLAG_STOP,
    KNOWN_FLAGS,
    MAGIC,
    MESSAGE_TYPES,
    PROTOCOL_VERSION,
    STOP_CAUSE_MASK,
    STOP_CAUSE_SHIFT,
    Command,
    Echo,
    EStop,
    EStopAction,
    Header,
    Heartbeat,
    LogState,
    Message,
    MocapPose,
    Mode,
    MsgType,
    PeerClock,
    Role,
    State,
    StopCause,
)

T = TypeVar("T")

HEADER = struct.Struct("<4sBBHQQq")  # magic, version, type, payload length, session, seq, stamp
HEADER_SIZE = HEADER.size  # 32
MAX_MESSAGE_BYTES = 8192

_COMMAND = struct.Struct("<dddI")  # left_m, right_m, spine_rad, flags
_HEARTBEAT = struct.Struct("<BdB")  # role, uptime_s, echo count
_ECHO = struct.Struct("<Qqq")  # peer session, t1_ns (its stamp), t2_ns (receive time)
_ESTOP = struct.Struct("<B")  # action
_MOCAP = struct.Struct("<3d4dqBB")  # position, quaternion wxyz, capture_ns, tracked, name length
_STATE = struct.Struct("<BBBBQddQdddQBBQQQ")  # see docs/protocol.md, State
_CLOCK = struct.Struct("<QdddI")  # peer session, offset_s, uncertainty_s, rtt_s, jumps
_U8 = struct.Struct("<B")
_U64 = struct.Struct("<Q")

MAX_JOINTS = 64
MAX_REASON_BYTES = 255
MAX_DRIVER_BYTES = 64
MAX_REJECTION_KINDS = 32
MAX_REJECTION_CODE_BYTES = 32
MAX_FAULTS = 16
MAX_FAULT_BYTES = 255
MAX_BODY_BYTES = 64
MAX_ECHOES = 16
MAX_CLOCKS = 16
MAX_POSITION_M = 1000.0
QUAT_NORM_TOL = 0.01
_U64_MAX = (1 << 64) - 1
_I64_MAX = (1 << 63) - 1


# -- value checks shared by encode and decode -------------------------------------------------


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise NonFinite(f"{name} is {v!r}; every float must be finite")


def _uint(name: str, value: int, hi: int = _U64_MAX) -> None:
    if type(value) is not int or not 0 <= value <= hi:  # exact int: refuses bool and IntEnum
        raise OutOfRange(f"{name} is {value!r}; allowed integers 0..{hi}")


def _non_negative(name: str, value: float) -> None:
    _finite(name, value)
    if value < 0.0:
        raise OutOfRange(f"{name} is {value!r}; must be >= 0")


def _enum(name: str, value: Any, enum: type) -> Any:
    try:
        return enum(value)
    except ValueError:
        allowed = ", ".join(f"{m.value} ({m.name})" for m in enum)
        raise OutOfRange(f"{name} is {value!r}; allowed {allowed}") from None


def _text(name: str, value: str, max_bytes: int, min_bytes: int = 0) -> bytes:
    if not isinstance(value, str):
        raise OutOfRange(f"{name} must be a string, got {type(value).__name__}")
    raw = value.encode("utf-8")
    if not min_bytes <= len(raw) <= max_bytes:
        raise OutOfRange(f"{name} is {len(raw)} bytes of UTF-8; allowed {min_bytes}..{max_bytes}")
    return raw


def _check_header(h: Header) -> None:
    _uint("header.session", h.session)
    if h.session == 0:
        raise OutOfRange("header.session is 0; session 0 is reserved (use new_session_id())")
    _uint("header.seq", h.seq)
    _uint("header.stamp_ns", h.stamp_ns, _I64_MAX)


def _check_command(m: Command) -> None:
    _finite("command", m.left_m, m.right_m, m.spine_rad)
    _uint("command.flags", m.flags, 0xFFFFFFFF)
    if m.flags & ~KNOWN_FLAGS:
        raise OutOfRange(
            f"command.flags 0x{m.flags:08x} sets reserved bits; allowed mask 0x{KNOWN_FLAGS:08x}"
        )
    cause = (m.flags & STOP_CAUSE_MASK) >> STOP_CAUSE_SHIFT
    if cause and not m.flags & FLAG_STOP:
        raise OutOfRange(f"command.flags 0x{m.flags:08x} gives a stop cause without STOP (bit 0)")
    if cause not in StopCause._value2member_map_:
        raise OutOfRange(
            f"command.flags stop cause {cause} is unknown; known 0-{max(StopCause)} (docs/protocol.md)"
        )


def _check_heartbeat(m: Heartbeat) -> None:
    _enum("heartbeat.role", m.role, Role)
    _non_negative("heartbeat.uptime_s", m.uptime_s)
    if len(m.echoes) > MAX_ECHOES:
        raise OutOfRange(f"heartbeat has {len(m.echoes)} echoes; at most {MAX_ECHOES}")
    seen = set()
    for e in m.echoes:
        _uint("heartbeat.echo.session", e.session)
        if e.session == 0:
            raise OutOfRange("heartbeat.echo.session is 0; session 0 is reserved")
        if e.session in seen:
            raise OutOfRange(f"heartbeat echoes session {e.session:016x} twice")
        seen.add(e.session)
        _uint("heartbeat.echo.t1_ns", e.t1_ns, _I64_MAX)
        _uint("heartbeat.echo.t2_ns", e.t2_ns, _I64_MAX)


def _check_estop(m: EStop) -> None:
    _enum("estop.action", m.action, EStopAction)


def _check_mocap(m: MocapPose) -> None:
    _text("mocap.body", m.body, MAX_BODY_BYTES, 1)
    if len(m.position) != 3 or len(m.quaternion) != 4:
        raise OutOfRange("mocap pose needs 3 position and 4 quaternion values")
    _finite("mocap.position", *m.position)
    _finite("mocap.quaternion", *m.quaternion)
    if any(abs(p) > MAX_POSITION_M for p in m.position):
        raise OutOfRange(f"mocap.position {m.position} is beyond ±{MAX_POSITION_M} m")
    norm = math.sqrt(sum(q * q for q in m.quaternion))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        raise OutOfRange(f"mocap.quaternion norm is {norm:.6g}; must be 1 ± {QUAT_NORM_TOL}")
    _uint("mocap.capture_ns", m.capture_ns, _I64_MAX)


def _check_state(m: State) -> None:
    _enum("state.mode", m.mode, Mode)
    if (m.last_cmd_seq is None) != (m.last_cmd_age_s is None):
        raise OutOfRange("state.last_cmd_seq and last_cmd_age_s must both be set or both None")
    if m.last_cmd_seq is not None:
        _uint("state.last_cmd_seq", m.last_cmd_seq)
        _non_negative("state.last_cmd_age_s", m.last_cmd_age_s)  # type: ignore[arg-type]
    if m.sim_time_s is not None:
        _non_negative("state.sim_time_s", m.sim_time_s)
    n = len(m.measured)
    if n > MAX_JOINTS or len(m.applied) != n:
        raise OutOfRange(
            f"state has {n} measured and {len(m.applied)} applied joints; "
            f"both must have the same count, at most {MAX_JOINTS}"
        )
    _finite("state.measured", *m.measured)
    _finite("state.applied", *m.applied)
    _uint("state.clamp_count", m.clamp_count)
    _uint("state.overruns", m.overruns)
    for name in ("period_p50_s", "period_p99_s", "period_max_s"):
        _non_negative(f"state.{name}", getattr(m, name))
    _text("state.mode_reason", m.mode_reason, MAX_REASON_BYTES)
    _text("state.driver", m.driver, MAX_DRIVER_BYTES)
    if len(m.rejections) > MAX_REJECTION_KINDS:
        raise OutOfRange(
            f"state has {len(m.rejections)} rejection kinds; at most {MAX_REJECTION_KINDS}"
        )
    for code, count in m.rejections.items():
        _text("state.rejections code", code, MAX_REJECTION_CODE_BYTES, 1)
        _uint(f"state.rejections[{code!r}]", count)
    if len(m.faults) > MAX_FAULTS:
        raise OutOfRange(f"state has {len(m.faults)} faults; at most {MAX_FAULTS}")
    for text in m.faults:
        _text("state.faults entry", text, MAX_FAULT_BYTES)
    if type(m.armed) is not bool:
        raise OutOfRange(f"state.armed is {m.armed!r}; must be True or False")
    _enum("state.log_state", m.log_state, LogState)
    for name in ("log_records", "log_dropped", "log_faults"):
        _uint(f"state.{name}", getattr(m, name))
    if len(m.clocks) > MAX_CLOCKS:
        raise OutOfRange(f"state has {len(m.clocks)} clock entries; at most {MAX_CLOCKS}")
    sessions = set()
    for c in m.clocks:
        _uint("state.clocks.session", c.session)
        if c.session == 0 or c.session in sessions:
            raise OutOfRange(f"state.clocks.session {c.session:016x} is 0 or appears twice")
        sessions.add(c.session)
        _finite("state.clocks.offset_s", c.offset_s)
        _non_negative("state.clocks.uncertainty_s", c.uncertainty_s)
        _non_negative("state.clocks.rtt_s", c.rtt_s)
        _uint("state.clocks.jumps", c.jumps, 0xFFFFFFFF)


# -- payload packing --------------------------------------------------------------------------


def _pack_command(m: Command) -> bytes:
    return _COMMAND.pack(m.left_m, m.right_m, m.spine_rad, m.flags)


def _pack_heartbeat(m: Heartbeat) -> bytes:
    head = _HEARTBEAT.pack(int(m.role), m.uptime_s, len(m.echoes))
    return head + b"".join(_ECHO.pack(e.session, e.t1_ns, e.t2_ns) for e in m.echoes)


def _pack_estop(m: EStop) -> bytes:
    return _ESTOP.pack(int(m.action))


def _pack_mocap(m: MocapPose) -> bytes:
    name = m.body.encode("utf-8")
    return (
        _MOCAP.pack(*m.position, *m.quaternion, m.capture_ns, 1 if m.tracked else 0, len(name))
        + name
    )


def _short_text(value: str) -> bytes:
    raw = value.encode("utf-8")
    return _U8.pack(len(raw)) + raw


def _pack_state(m: State) -> bytes:
    n = len(m.measured)
    has_cmd = m.last_cmd_seq is not None
    has_sim = m.sim_time_s is not None
    parts = [
        _STATE.pack(
            int(m.mode),
            int(has_cmd),
            int(has_sim),
            n,
            m.last_cmd_seq if has_cmd else 0,
            m.last_cmd_age_s if has_cmd else 0.0,
            m.sim_time_s if has_sim else 0.0,
            m.clamp_count,
            m.period_p50_s,
            m.period_p99_s,
            m.period_max_s,
            m.overruns,
            int(m.armed),
            int(m.log_state),
            m.log_records,
            m.log_dropped,
            m.log_faults,
        ),
        struct.pack(f"<{2 * n}d", *m.measured, *m.applied),
        _short_text(m.mode_reason),
        _short_text(m.driver),
        _U8.pack(len(m.rejections)),
    ]
    for code, count in m.rejections.items():
        parts += [_short_text(code), _U64.pack(count)]
    parts.append(_U8.pack(len(m.faults)))
    parts += [_short_text(text) for text in m.faults]
    parts.append(_U8.pack(len(m.clocks)))
    parts += [
        _CLOCK.pack(c.session, c.offset_s, c.uncertainty_s, c.rtt_s, c.jumps) for c in m.clocks
    ]
    return b"".join(parts)


# -- payload unpacking ------------------------------------------------------------------------


def _need(payload: memoryview, offset: int, size: int, what: str) -> None:
    if offset + size > len(payload):
        raise TruncatedMessage(
            f"payload ends at byte {len(payload)} inside {what} (needs {offset + size})"
        )


def _fixed(payload: memoryview, layout: struct.Struct, what: str) -> tuple[Any, ...]:
    if len(payload) < layout.size:
        raise TruncatedMessage(f"{what} payload is {len(payload)} bytes; needs {layout.size}")
    if len(payload) > layout.size:
        raise Malformed(f"{what} payload is {len(payload)} bytes; must be exactly {layout.size}")
    return layout.unpack(payload)


def _flag(name: str, value: int) -> bool:
    if value not in (0, 1):
        raise OutOfRange(f"{name} is {value}; must be 0 or 1")
    return value == 1


def _read_text(payload: memoryview, offset: int, what: str) -> tuple[str, int]:
    _need(payload, offset, 1, f"{what} length")
    n = payload[offset]
    _need(payload, offset + 1, n, what)
    try:
        text = bytes(payload[offset + 1 : offset + 1 + n]).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise Malformed(f"{what} is not valid UTF-8 ({exc.reason})") from None
    return text, offset + 1 + n


def _unpack_command(p: memoryview, h: Header) -> Command:
    left, right, spine, flags = _fixed(p, _COMMAND, "command")
    return Command(left, right, spine, flags, h)


def _unpack_heartbeat(p: memoryview, h: Header) -> Heartbeat:
    if len(p) < _HEARTBEAT.size:
        raise TruncatedMessage(f"heartbeat payload is {len(p)} bytes; needs {_HEARTBEAT.size}")
    role, uptime, n = _HEARTBEAT.unpack_from(p)
    role = _enum("heartbeat.role", role, Role)
    if n > MAX_ECHOES:
        raise OutOfRange(f"heartbeat.n_echoes is {n}; at most {MAX_ECHOES}")
    size = _HEARTBEAT.size + _ECHO.size * n
    _need(p, 0, size, "heartbeat echoes")
    if len(p) > size:
        raise Malformed(f"heartbeat payload has {len(p) - size} trailing bytes")
    echoes = tuple(Echo(*_ECHO.unpack_from(p, _HEARTBEAT.size + _ECHO.size * i)) for i in range(n))
    return Heartbeat(role, uptime, echoes, h)


def _unpack_estop(p: memoryview, h: Header) -> EStop:
    (action,) = _fixed(p, _ESTOP, "estop")
    return EStop(_enum("estop.action", action, EStopAction), h)


def _unpack_mocap(p: memoryview, h: Header) -> MocapPose:
    _need(p, 0, _MOCAP.size, "mocap pose")
    *vals, capture_ns, tracked, n = _MOCAP.unpack_from(p)
    _need(p, _MOCAP.size, n, "mocap body name")
    if len(p) > _MOCAP.size + n:
        raise Malformed(f"mocap payload has {len(p) - _MOCAP.size - n} trailing bytes")
    body, _ = _read_text(p, _MOCAP.size - 1, "mocap body name")
    return MocapPose(
        body,
        tuple(vals[:3]),  # type: ignore[arg-type]
        tuple(vals[3:]),  # type: ignore[arg-type]
        capture_ns,
        _flag("mocap.tracked", tracked),
        h,
    )


def _zero_bits(value: float) -> bool:
    return value == 0.0 and math.copysign(1.0, value) > 0.0


def _unpack_state(p: memoryview, h: Header) -> State:
    _need(p, 0, _STATE.size, "state fixed part")
    (mode, has_cmd, has_sim, n, seq, age, sim_t, clamps, p50, p99, pmax, overruns) = (
        _STATE.unpack_from(p)[:12]
    )
    armed, log_state, log_records, log_dropped, log_faults = _STATE.unpack_from(p)[12:]
    has_cmd = _flag("state.has_cmd", has_cmd)
    has_sim = _flag("state.has_sim", has_sim)
    if n > MAX_JOINTS:
        raise OutOfRange(f"state.n_joints is {n}; at most {MAX_JOINTS}")
    off = _STATE.size
    _need(p, off, 16 * n, "state joint positions")
    joints = struct.unpack_from(f"<{2 * n}d", p, off)
    off += 16 * n
    reason, off = _read_text(p, off, "state.mode_reason")
    driver, off = _read_text(p, off, "state.driver")
    _need(p, off, 1, "state rejection count")
    n_rej = p[off]
    off += 1
    if n_rej > MAX_REJECTION_KINDS:
        raise OutOfRange(f"state has {n_rej} rejection kinds; at most {MAX_REJECTION_KINDS}")
    rejections: dict[str, int] = {}
    for _ in range(n_rej):
        code, off = _read_text(p, off, "state rejection code")
        _need(p, off, 8, "state rejection count")
        if code in rejections:
            raise Malformed(f"state rejection code {code!r} appears twice")
        (rejections[code],) = _U64.unpack_from(p, off)
        off += 8
    _need(p, off, 1, "state fault count")
    n_faults = p[off]
    off += 1
    if n_faults > MAX_FAULTS:
        raise OutOfRange(f"state has {n_faults} faults; at most {MAX_FAULTS}")
    faults = []
    for _ in range(n_faults):
        text, off = _read_text(p, off, "state fault text")
        faults.append(text)
    _need(p, off, 1, "state clock count")
    n_clocks = p[off]
    off += 1
    if n_clocks > MAX_CLOCKS:
        raise OutOfRange(f"state has {n_clocks} clock entries; at most {MAX_CLOCKS}")
    _need(p, off, _CLOCK.size * n_clocks, "state clock entries")
    clocks = []
    for _ in range(n_clocks):
        clocks.append(PeerClock(*_CLOCK.unpack_from(p, off)))
        off += _CLOCK.size
    if off != len(p):
        raise Malformed(f"state payload has {len(p) - off} trailing bytes")
    # Absent fields must be all-zero bytes, so every accepted buffer has one canonical encoding.
    if not has_cmd and (seq != 0 or not _zero_bits(age)):
        raise Malformed("state.has_cmd is 0 but last_cmd_seq/last_cmd_age_s are not zero")
    if not has_sim and not _zero_bits(sim_t):
        raise Malformed("state.has_sim is 0 but sim_time_s is not zero")
    return State(
        mode=_enum("state.mode", mode, Mode),
        mode_reason=reason,
        last_cmd_seq=seq if has_cmd else None,
        last_cmd_age_s=age if has_cmd else None,
        measured=tuple(joints[:n]),
        applied=tuple(joints[n:]),
        clamp_count=clamps,
        rejections=rejections,
        period_p50_s=p50,
        period_p99_s=p99,
        period_max_s=pmax,
        overruns=overruns,
        faults=tuple(faults),
        driver=driver,
        sim_time_s=sim_t if has_sim else None,
        armed=_flag("state.armed", armed),
        log_state=_enum("state.log_state", log_state, LogState),
        log_records=log_records,
        log_dropped=log_dropped,
        log_faults=log_faults,
        clocks=tuple(clocks),
        header=h,
    )


_Codec = tuple[Callable[[Any], None], Callable[[Any], bytes], Callable[[memoryview, Header], Any]]
_CODECS: dict[MsgType, _Codec] = {
    MsgType.COMMAND: (_check_command, _pack_command, _unpack_command),
    MsgType.STATE: (_check_state, _pack_state, _unpack_state),
    MsgType.HEARTBEAT: (_check_heartbeat, _pack_heartbeat, _unpack_heartbeat),
    MsgType.ESTOP: (_check_estop, _pack_estop, _unpack_estop),
    MsgType.MOCAP_POSE: (_check_mocap, _pack_mocap, _unpack_mocap),
}
_CLASSES: dict[MsgType, type] = {t: cls for cls, t in MESSAGE_TYPES.items()}
_TYPES: dict[int, MsgType] = {int(t): t for t in MsgType}


# -- public API -------------------------------------------------------------------------------


def encode(msg: Message) -> bytes:
    """The wire bytes of ``msg`` (header included); raises the ProtocolError a receiver would."""
    msg_type = MESSAGE_TYPES.get(type(msg))
    if msg_type is None:
        raise WrongType(f"cannot encode {type(msg).__name__}; not a protocol message")
    check, pack, _ = _CODECS[msg_type]
    _check_header(msg.header)
    check(msg)
    payload = pack(msg)
    if HEADER_SIZE + len(payload) > MAX_MESSAGE_BYTES:
        raise TooLarge(
            f"{msg_type.name} would be {HEADER_SIZE + len(payload)} bytes; max {MAX_MESSAGE_BYTES}"
        )
    h = msg.header
    head = HEADER.pack(
        MAGIC, PROTOCOL_VERSION, int(msg_type), len(payload), h.session, h.seq, h.stamp_ns
    )
    return head + payload


def decode_header(buf: bytes | bytearray | memoryview) -> tuple[MsgType, Header, memoryview]:
    """Check size, magic, version, type and length; return the type, header and payload."""
    view = memoryview(buf).cast("B") if not isinstance(buf, bytes) else memoryview(buf)
    if len(view) > MAX_MESSAGE_BYTES:
        raise TooLarge(f"message is {len(view)} bytes; max {MAX_MESSAGE_BYTES}")
    if len(view) < HEADER_SIZE:
        raise TruncatedMessage(f"message is {len(view)} bytes; the header alone is {HEADER_SIZE}")
    magic, version, type_byte, length, session, seq, stamp = HEADER.unpack_from(view)
    if magic != MAGIC:
        raise BadMagic(f"magic is {magic!r}; expected {MAGIC!r}")
    if version != PROTOCOL_VERSION:
        raise WrongVersion(
            f"protocol version {version}; this build speaks {PROTOCOL_VERSION} (upgrade both sides)"
        )
    msg_type = _TYPES.get(type_byte)
    if msg_type is None:
        raise WrongType(f"unknown message type {type_byte}")
    end = HEADER_SIZE + length
    if end > len(view):
        raise TruncatedMessage(
            f"header declares {length} payload bytes; {len(view) - HEADER_SIZE} present"
        )
    if end < len(view):
        raise Malformed(f"{len(view) - end} bytes after the declared payload of {length}")
    header = Header(session, seq, stamp)
    _check_header(header)
    return msg_type, header, view[HEADER_SIZE:end]


@overload
def decode(buf: bytes | bytearray | memoryview, expected_type: type[T]) -> T: ...
@overload
def decode(buf: bytes | bytearray | memoryview, expected_type: None = None) -> Message: ...
def decode(buf: bytes | bytearray | memoryview, expected_type: type | None = None) -> Any:
    """Parse and validate ``buf``; ``expected_type`` (a message class) refuses any other type."""
    msg_type, header, payload = decode_header(buf)
    if expected_type is not None and _CLASSES[msg_type] is not expected_type:
        name = getattr(expected_type, "__name__", str(expected_type))
        raise WrongType(f"got a {_CLASSES[msg_type].__name__} message; expected {name}")
    check, _, unpack = _CODECS[msg_type]
    try:
        msg = unpack(payload, header)
    except struct.error as exc:  # a layout bug would surface here; report it as malformed
        raise Malformed(str(exc)) from None
    check(msg)
    return msg
