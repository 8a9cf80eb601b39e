"""A protocol peer written from docs/protocol.md alone: its own struct layouts, no project codec.

Used by the hardware-in-the-loop tests wherever the test itself talks to the robot, so what
they check is the documented wire format, not the project's encoder agreeing with itself.
``DocPeer`` builds messages; ``DocSession`` also owns a zenoh session (zenoh's default
configuration, like any third-party client) to publish them. Update the layouts here, in one
place, when the document changes.
"""

from __future__ import annotations

import secrets
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

MAGIC = b"SLMD"
VERSION = 2
COMMAND, STATE, HEARTBEAT, ESTOP, MOCAP_POSE = 1, 2, 3, 4, 5
ROLE_ONBOARD, ROLE_OFFBOARD, ROLE_OPERATOR = 1, 2, 3
ESTOP_LATCH, ESTOP_RESET, ESTOP_ARM = 1, 2, 3
FLAG_STOP = 1
STOP_CAUSE_SHIFT = 8  # Command flags bits 8-15: why a STOP stops (docs/protocol.md, Command)
U64_MAX = 2**64 - 1
MODES = {0: "STAND", 1: "WALK", 2: "SAFE_STOP", 3: "ESTOP", 4: "FAULT"}
LOG_STATES = {0: "OFF", 1: "RECORDING", 2: "FAILED"}

HEADER = struct.Struct("<4sBBHQQq")
COMMAND_PAYLOAD = struct.Struct("<dddI")
HEARTBEAT_FIXED = struct.Struct("<BdB")
ECHO = struct.Struct("<Qqq")
STATE_FIXED = struct.Struct("<BBBBQddQdddQBBQQQ")
CLOCK = struct.Struct("<QdddI")
MOCAP_FIXED = struct.Struct("<3d4dqBB")


def message(msg_type: int, payload: bytes, session: int, seq: int, stamp_ns: int) -> bytes:
    """One message: the 32-byte header followed by ``payload``."""
    return HEADER.pack(MAGIC, VERSION, msg_type, len(payload), session, seq, stamp_ns) + payload


def header_fields(buf: bytes) -> tuple[int, int, int, int]:
    """(type, session, seq, stamp_ns) of a received message's header."""
    _magic, _version, msg_type, _n, session, seq, stamp = HEADER.unpack_from(buf)
    return msg_type, session, seq, stamp


@dataclass
class Parsed:
    """A header and its payload."""

    type: int
    session: int
    seq: int
    stamp_ns: int
    payload: bytes


def parse(buf: bytes) -> Parsed:
    """Split a message into header fields and payload (raises ValueError on a bad header)."""
    magic, version, kind, n, session, seq, stamp = HEADER.unpack_from(buf)
    if magic != MAGIC or version != VERSION or len(buf) != HEADER.size + n:
        raise ValueError(f"not a version-{VERSION} message")
    return Parsed(kind, session, seq, stamp, bytes(buf[HEADER.size :]))


def heartbeat_fields(payload: bytes) -> tuple[int, float, list[tuple[int, int, int]]]:
    """(role, uptime_s, [(session, t1_ns, t2_ns), ...])."""
    role, uptime, n = HEARTBEAT_FIXED.unpack_from(payload)
    echoes = [ECHO.unpack_from(payload, HEARTBEAT_FIXED.size + ECHO.size * i) for i in range(n)]
    return role, uptime, echoes


def _text(payload: bytes, off: int) -> tuple[str, int]:
    n = payload[off]
    return payload[off + 1 : off + 1 + n].decode(), off + 1 + n


def state_fields(payload: bytes) -> dict:
    """The documented State fields this test uses."""
    f = STATE_FIXED.unpack_from(payload)
    n = f[3]
    off = STATE_FIXED.size + 16 * n
    reason, off = _text(payload, off)
    _driver, off = _text(payload, off)
    n_rejections = payload[off]
    off += 1
    rejections = {}
    for _ in range(n_rejections):
        code, off = _text(payload, off)
        (rejections[code],) = struct.unpack_from("<Q", payload, off)
        off += 8
    faults = []
    n_faults = payload[off]
    off += 1
    for _ in range(n_faults):
        text, off = _text(payload, off)
        faults.append(text)
    n_clocks = payload[off]
    off += 1
    clocks = {}
    for _ in range(n_clocks):
        session, offset, unc, rtt, jumps = CLOCK.unpack_from(payload, off)
        clocks[session] = {"offset_s": offset, "uncertainty_s": unc, "rtt_s": rtt, "jumps": jumps}
        off += CLOCK.size
    assert off == len(payload), "State payload must end after the last clock entry"
    return {
        "mode": MODES[f[0]],
        "reason": reason,
        "armed": f[12] == 1,
        "log_state": LOG_STATES[f[13]],
        "log_records": f[14],
        "log_dropped": f[15],
        "log_faults": f[16],
        "faults": faults,
        "clocks": clocks,
        "rejections": rejections,
        "has_cmd": f[1] == 1,
    }


def mocap_fields(payload: bytes) -> tuple[tuple[float, ...], tuple[float, ...], int, bool, str]:
    """(position, quaternion, capture_ns, tracked, body)."""
    *vals, capture_ns, tracked, n = MOCAP_FIXED.unpack_from(payload)
    body = payload[MOCAP_FIXED.size : MOCAP_FIXED.size + n].decode()
    return tuple(vals[:3]), tuple(vals[3:]), capture_ns, tracked == 1, body


def mocap_payload(
    position: tuple[float, ...], quaternion: tuple[float, ...], capture_ns: int, body: str
) -> bytes:
    """A tracked MocapPose payload."""
    name = body.encode()
    return MOCAP_FIXED.pack(*position, *quaternion, capture_ns, 1, len(name)) + name


@dataclass
class DocPeer:
    """One sender: a random session, its own sequence numbers, a wall clock shifted by ``shift_s``."""

    shift_s: float = 0.0
    session: int = field(default_factory=lambda: secrets.randbits(63) | 1)
    seq: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def now_ns(self) -> int:
        """This peer's wall clock."""
        return time.time_ns() + round(self.shift_s * 1e9)

    def message(self, kind: int, payload: bytes, stamp_ns: int | None = None) -> bytes:
        """Header + payload, stamped now on this peer's clock unless ``stamp_ns`` is given."""
        with self.lock:
            self.seq += 1
            stamp = self.now_ns() if stamp_ns is None else stamp_ns
            return HEADER.pack(
                MAGIC, VERSION, kind, len(payload), self.session, self.seq, stamp
            ) + (payload)

    def heartbeat(self, role: int, uptime_s: float, echoes: list[tuple[int, int, int]]) -> bytes:
        """A Heartbeat echoing ``(session, t1_ns, t2_ns)`` entries."""
        payload = HEARTBEAT_FIXED.pack(role, uptime_s, len(echoes)) + b"".join(
            ECHO.pack(*e) for e in echoes
        )
        return self.message(HEARTBEAT, payload)

    def estop(self, action: int) -> bytes:
        """An EStop request."""
        return self.message(ESTOP, struct.pack("<B", action))


class FreezingRelay:
    """Forwards the trunk mocap stream under another body name; ``freeze()`` then repeats the
    last pose with fresh stamps (a mocap server stuck on one frame while its clock runs on)."""

    def __init__(self, peer: DocPeer, publish, body: str = "relay") -> None:
        self.peer = peer
        self.body = body
        self._publish = publish
        self._frozen: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self.frozen_at: float | None = None
        self._last: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    def freeze(self) -> float:
        """Freeze on the last pose now; the monotonic time it happened."""
        self._frozen = self._last
        self.frozen_at = time.monotonic()
        return self.frozen_at

    def on_pose(self, _key: str, payload: bytes) -> None:
        """Subscriber callback for the trunk stream."""
        try:
            msg = parse(payload)
        except (ValueError, struct.error):
            return
        position, quaternion, capture_ns, tracked, _body = mocap_fields(msg.payload)
        if not tracked:
            return
        self._last = (position, quaternion)
        pose = self._frozen or self._last
        now = self.peer.now_ns()
        # Fresh capture and send stamps: only the pose itself is stuck.
        out = mocap_payload(pose[0], pose[1], now if self._frozen else capture_ns, self.body)
        self._publish(self.peer.message(MOCAP_POSE, out, now))


@dataclass(frozen=True)
class TlsIdentity:
    """A certificate and key signed by the robot's CA, as docs/security.md describes them."""

    name: str
    ca: str
    cert: str
    key: str


def tls_identity(keys_dir: str, name: str, ca_dir: str | None = None) -> TlsIdentity:
    """``name``'s files in ``keys_dir`` (``<name>.crt``, ``<name>.key``; ``ca.crt`` of
    ``ca_dir`` or ``keys_dir``)."""
    return TlsIdentity(
        name, f"{ca_dir or keys_dir}/ca.crt", f"{keys_dir}/{name}.crt", f"{keys_dir}/{name}.key"
    )


class DocSession:
    """One sender session on its own zenoh session (zenoh's default configuration, like any
    third-party client), stamping with this host's wall clock shifted by ``clock_skew_s``.

    With ``tls`` it connects with mutual TLS as that identity (the zenoh settings docs/security.md
    lists) and publishes under its name, ``<key>/<name>``, as a secure link requires.
    """

    def __init__(
        self,
        endpoint: str,
        robot_id: str,
        clock_skew_s: float = 0.0,
        tls: TlsIdentity | None = None,
        mode: str = "peer",
    ) -> None:
        import zenoh

        conf = zenoh.Config()
        conf.insert_json5("mode", f'"{mode}"')
        conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.name_suffix = ""
        if tls is not None:
            base = "transport/link/tls"
            conf.insert_json5(f"{base}/root_ca_certificate", f'"{tls.ca}"')
            conf.insert_json5(f"{base}/connect_certificate", f'"{tls.cert}"')
            conf.insert_json5(f"{base}/connect_private_key", f'"{tls.key}"')
            conf.insert_json5(f"{base}/enable_mtls", "true")
            self.name_suffix = f"/{tls.name}"
        self.session: Any = zenoh.open(conf)
        self._subs: list[Any] = []
        self.root = f"salamander/{robot_id}"
        self.skew_ns = round(clock_skew_s * 1e9)
        self.sid = secrets.randbits(63) | 1
        self.seq = 0
        self._pubs: dict[str, Any] = {}
        self._block = zenoh.CongestionControl.BLOCK

    def stamp(self) -> int:
        """This peer's (possibly skewed) wall clock, ns since the Unix epoch."""
        return time.time_ns() + self.skew_ns

    def next_seq(self) -> int:
        """The next sequence number of this session."""
        self.seq += 1
        return self.seq

    def put(self, suffix: str, data: bytes) -> None:
        """Publish raw bytes on ``salamander/<robot_id>/<suffix>`` (blocking under congestion)."""
        pub = self._pubs.get(suffix)
        if pub is None:
            pub = self.session.declare_publisher(
                f"{self.root}/{suffix}{self.name_suffix}", congestion_control=self._block
            )
            self._pubs[suffix] = pub
        pub.put(data)

    def estop(self, action: int = ESTOP_LATCH) -> None:
        """An EStop request (ESTOP, RESET or ARM)."""
        payload = struct.pack("<B", action)
        self.put("estop", message(ESTOP, payload, self.sid, self.next_seq(), self.stamp()))

    def command(self, left: float, right: float, spine: float = 0.0, flags: int = 0) -> None:
        """A Command, followed by an offboard Heartbeat (as a planner sends them)."""
        payload = COMMAND_PAYLOAD.pack(left, right, spine, flags)
        self.put("cmd", message(COMMAND, payload, self.sid, self.next_seq(), self.stamp()))
        hb = HEARTBEAT_FIXED.pack(ROLE_OFFBOARD, 1.0, 0)
        self.put(
            "heartbeat/offboard", message(HEARTBEAT, hb, self.sid, self.next_seq(), self.stamp())
        )

    def heartbeat(self, role: int = ROLE_OFFBOARD) -> None:
        """A Heartbeat without echoes."""
        hb = HEARTBEAT_FIXED.pack(role, 1.0, 0)
        self.put(
            "heartbeat/offboard", message(HEARTBEAT, hb, self.sid, self.next_seq(), self.stamp())
        )

    def subscribe(self, suffix: str, callback: Any) -> None:
        """Call ``callback(payload)`` for each sample on ``salamander/<robot_id>/<suffix>`` (on a
        secure link whoever published it: the key then ends in the sender's name)."""
        key = f"{self.root}/{suffix}" + ("/*" if self.name_suffix else "")
        self._subs.append(
            self.session.declare_subscriber(key, lambda s: callback(s.payload.to_bytes()))
        )

    def close(self) -> None:
        """Undeclare the publishers and close the zenoh session."""
        for sub in self._subs:
            sub.undeclare()
        for pub in self._pubs.values():
            pub.undeclare()
        self.session.close()

    def __enter__(self) -> DocSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def put_big(endpoint: str, robot_id: str, suffix: str, n_bytes: int) -> None:
    """Publish ``n_bytes`` of zeros on ``salamander/<robot_id>/<suffix>`` from a fresh session."""
    with DocSession(endpoint, robot_id) as peer:
        time.sleep(0.5)  # zenoh routes a new session's publications after a moment
        peer.put(suffix, bytes(n_bytes))
        time.sleep(0.5)


if __name__ == "__main__":
    # python -m tests.hil.doc_peer ENDPOINT ROBOT_ID KEY_SUFFIX N_BYTES: an oversized message
    # from a process of its own, as another host would send it.
    put_big(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
