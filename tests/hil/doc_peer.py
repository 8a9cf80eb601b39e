"""A protocol peer written from docs/protocol.md alone: its own struct packing, its own zenoh session.

Nothing here imports the project's codec, sender or link, so the HIL tests that use it check the
robot against the documented wire format, the way an independent client would talk to it. The
tables it follows (update them here, in one place, when the document changes):

- header, 32 bytes: ``magic "SLMD", u8 version 1, u8 type, u16 payload_len, u64 session,
  u64 seq, i64 stamp_ns`` (little-endian, no padding);
- Command (type 1): ``f64 left_m, f64 right_m, f64 spine_rad, u32 flags`` (bit 0 STOP);
- Heartbeat (type 3): ``u8 role (2 offboard), f64 uptime_s``;
- EStop (type 4): ``u8 action`` (1 ESTOP, 2 RESET, 3 ARM);
- keys: ``salamander/<robot_id>/cmd``, ``.../estop``, ``.../heartbeat/offboard``.
"""

from __future__ import annotations

import secrets
import struct
import sys
import time
from typing import Any

HEADER = struct.Struct("<4sBBHQQq")
COMMAND = struct.Struct("<dddI")
HEARTBEAT = struct.Struct("<Bd")
ESTOP = struct.Struct("<B")

MAGIC = b"SLMD"
VERSION = 1
TYPE_COMMAND, TYPE_HEARTBEAT, TYPE_ESTOP = 1, 3, 4
ROLE_OFFBOARD = 2
ESTOP_ACTION, RESET_ACTION, ARM_ACTION = 1, 2, 3
FLAG_STOP = 1
U64_MAX = 2**64 - 1


def message(msg_type: int, payload: bytes, session: int, seq: int, stamp_ns: int) -> bytes:
    """One message: the 32-byte header followed by ``payload``."""
    return HEADER.pack(MAGIC, VERSION, msg_type, len(payload), session, seq, stamp_ns) + payload


def header_fields(buf: bytes) -> tuple[int, int, int, int]:
    """(type, session, seq, stamp_ns) of a received message's header."""
    _magic, _version, msg_type, _n, session, seq, stamp = HEADER.unpack_from(buf)
    return msg_type, session, seq, stamp


class DocPeer:
    """One sender session on its own zenoh session (zenoh's default configuration, like any
    third-party client), stamping with this host's wall clock shifted by ``clock_skew_s``."""

    def __init__(self, endpoint: str, robot_id: str, clock_skew_s: float = 0.0) -> None:
        import zenoh

        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session: Any = zenoh.open(conf)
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
                f"{self.root}/{suffix}", congestion_control=self._block
            )
            self._pubs[suffix] = pub
        pub.put(data)

    def estop(self, action: int = ESTOP_ACTION) -> None:
        """An EStop request (ESTOP, RESET or ARM)."""
        payload = ESTOP.pack(action)
        self.put("estop", message(TYPE_ESTOP, payload, self.sid, self.next_seq(), self.stamp()))

    def command(self, left: float, right: float, spine: float = 0.0, flags: int = 0) -> None:
        """A Command, followed by an offboard Heartbeat (as a planner sends them)."""
        payload = COMMAND.pack(left, right, spine, flags)
        self.put("cmd", message(TYPE_COMMAND, payload, self.sid, self.next_seq(), self.stamp()))
        hb = HEARTBEAT.pack(ROLE_OFFBOARD, 1.0)
        self.put(
            "heartbeat/offboard",
            message(TYPE_HEARTBEAT, hb, self.sid, self.next_seq(), self.stamp()),
        )

    def close(self) -> None:
        """Undeclare the publishers and close the zenoh session."""
        for pub in self._pubs.values():
            pub.undeclare()
        self.session.close()

    def __enter__(self) -> DocPeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def put_big(endpoint: str, robot_id: str, suffix: str, n_bytes: int) -> None:
    """Publish ``n_bytes`` of zeros on ``salamander/<robot_id>/<suffix>`` from a fresh session."""
    with DocPeer(endpoint, robot_id) as peer:
        time.sleep(0.5)  # zenoh routes a new session's publications after a moment
        peer.put(suffix, bytes(n_bytes))
        time.sleep(0.5)


if __name__ == "__main__":
    # python -m tests.hil.doc_peer ENDPOINT ROBOT_ID KEY_SUFFIX N_BYTES: an oversized message
    # from a process of its own, as another host would send it.
    put_big(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
