"""Protocol messages: frozen dataclasses with SI units, each carrying a :class:`Header`.

The wire layout of every message is in ``docs/protocol.md``; :mod:`wire.protocol.codec`
implements it.
"""

from __future__ import annotations

import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum

from wire.command import STOP as STOP_COMMAND
from wire.command import LocomotionCommand

MAGIC = b"SLMD"
PROTOCOL_VERSION = 2


class MsgType(IntEnum):
    """Message type byte of the header."""

    COMMAND = 1
    STATE = 2
    HEARTBEAT = 3
    ESTOP = 4
    MOCAP_POSE = 5


class Mode(IntEnum):
    """Onboard mode as sent in :class:`State` (names match :class:`onboard.modes.Mode`)."""

    STAND = 0
    WALK = 1
    SAFE_STOP = 2
    ESTOP = 3
    FAULT = 4


class Role(IntEnum):
    """Which process sends a heartbeat."""

    ONBOARD = 1
    OFFBOARD = 2
    OPERATOR = 3


class EStopAction(IntEnum):
    """Operator request: latch the e-stop, reset the latch, or arm the robot for walking."""

    ESTOP = 1
    RESET = 2
    ARM = 3


class LogState(IntEnum):
    """The onboard recorder in :class:`State`: none configured, recording, or off after a fault."""

    OFF = 0
    RECORDING = 1
    FAILED = 2


class StopCause(IntEnum):
    """Why a STOP command stops the robot: bits 8-15 of ``Command.flags`` (0: not given).

    The onboard reports it in its State (``mode_reason`` ``stop command: <text>``), so the robot's
    own state says why the planner stopped it.
    """

    UNSPECIFIED = 0
    OPERATOR = 1
    PATH_COMPLETE = 2
    CORRIDOR = 3
    MOCAP_STALE = 4
    MOCAP_FROZEN = 5
    HEARTBEAT_LOST = 6
    WAITING_FOR_ARM = 7
    ONBOARD_LATCHED = 8
    PLANNER_STOPPING = 9

    @property
    def text(self) -> str:
        """The cause as it appears in a mode reason (``mocap frozen``)."""
        return self.name.lower().replace("_", " ")


#: Command flag bits; all other bits are reserved and must be zero.
FLAG_STOP = 1 << 0
STOP_CAUSE_SHIFT = 8
STOP_CAUSE_MASK = 0xFF << STOP_CAUSE_SHIFT
KNOWN_FLAGS = FLAG_STOP | STOP_CAUSE_MASK


def stop_flags(cause: StopCause = StopCause.UNSPECIFIED) -> int:
    """The flags of a STOP command that gives ``cause``."""
    return FLAG_STOP | (int(cause) << STOP_CAUSE_SHIFT)


def new_session_id() -> int:
    """A random non-zero 64-bit sender session id, chosen once per process start."""
    while True:
        sid = secrets.randbits(64)
        if sid:
            return sid


@dataclass(frozen=True)
class Header:
    """Sender session id, per-sender sequence number and send time (ns, sender wall clock)."""

    session: int = 0
    seq: int = 0
    stamp_ns: int = 0


@dataclass(frozen=True)
class Command:
    """The paper's action: stride lengths (m), spine offset (rad) and flags (``FLAG_STOP``)."""

    left_m: float
    right_m: float
    spine_rad: float
    flags: int = 0
    header: Header = field(default_factory=Header)

    @property
    def stop(self) -> bool:
        """True when the sender asks the robot to stop (the STOP flag)."""
        return bool(self.flags & FLAG_STOP)

    @property
    def stop_cause(self) -> StopCause:
        """Why a STOP command stops the robot (``UNSPECIFIED`` when not given)."""
        return StopCause((self.flags & STOP_CAUSE_MASK) >> STOP_CAUSE_SHIFT)

    def to_locomotion(self) -> LocomotionCommand:
        """The locomotion command to apply; a STOP command is the standing command."""
        if self.stop:
            return STOP_COMMAND
        return LocomotionCommand(self.left_m, self.right_m, self.spine_rad)


@dataclass(frozen=True)
class PeerClock:
    """The onboard's estimate of one peer's clock: peer minus robot (s), ± uncertainty, round trip."""

    session: int
    offset_s: float
    uncertainty_s: float
    rtt_s: float
    jumps: int = 0


@dataclass(frozen=True)
class State:
    """Onboard state, published at >= 50 Hz.

    Ages and periods in s; joint positions in rad in the robot YAML's joint order; ``sim_time_s``
    is None on hardware; ``last_cmd_seq``/``last_cmd_age_s`` are None until a command is accepted.
    ``armed`` says whether walk commands are obeyed; ``log_*`` describe the recorder (records
    written, records dropped by a full queue, write faults); ``clocks`` holds one clock estimate
    per peer heard on the heartbeat exchange.
    """

    mode: Mode
    mode_reason: str
    last_cmd_seq: int | None
    last_cmd_age_s: float | None
    measured: tuple[float, ...]
    applied: tuple[float, ...]
    clamp_count: int
    rejections: Mapping[str, int]
    period_p50_s: float
    period_p99_s: float
    period_max_s: float
    overruns: int
    faults: tuple[str, ...]
    driver: str
    sim_time_s: float | None = None
    armed: bool = False
    log_state: LogState = LogState.OFF
    log_records: int = 0
    log_dropped: int = 0
    log_faults: int = 0
    clocks: tuple[PeerClock, ...] = ()
    header: Header = field(default_factory=Header)


@dataclass(frozen=True)
class Echo:
    """One peer heartbeat echoed back: its session, its ``stamp_ns`` (t1), when it arrived (t2)."""

    session: int
    t1_ns: int
    t2_ns: int


@dataclass(frozen=True)
class Heartbeat:
    """Liveness of one process (role, uptime in s) and the echoes of the heartbeats it heard.

    Each echo lets that peer close a four-timestamp clock exchange (``docs/protocol.md``, Clocks).
    """

    role: Role
    uptime_s: float
    echoes: tuple[Echo, ...] = ()
    header: Header = field(default_factory=Header)


@dataclass(frozen=True)
class EStop:
    """An operator request on the e-stop key: latch the e-stop, reset it, or arm the robot."""

    action: EStopAction
    header: Header = field(default_factory=Header)


@dataclass(frozen=True)
class MocapPose:
    """One rigid body's pose in the world frame: position (m), unit quaternion (w, x, y, z).

    ``capture_ns`` is when the frame was captured (sender wall clock, ns); untracked frames carry
    the last pose (or zeros and the identity) with ``tracked`` false.
    """

    body: str
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    capture_ns: int
    tracked: bool = True
    header: Header = field(default_factory=Header)


Message = Command | State | Heartbeat | EStop | MocapPose

MESSAGE_TYPES: dict[type, MsgType] = {
    Command: MsgType.COMMAND,
    State: MsgType.STATE,
    Heartbeat: MsgType.HEARTBEAT,
    EStop: MsgType.ESTOP,
    MocapPose: MsgType.MOCAP_POSE,
}
