"""The sending side: one session id per process and an increasing sequence number."""

from __future__ import annotations

from dataclasses import replace

from wire.protocol.codec import encode
from wire.protocol.messages import Header, Message, new_session_id


class Sender:
    """Stamps messages with this process's session id, the next sequence number and a time."""

    def __init__(self, session: int | None = None) -> None:
        self.session = new_session_id() if session is None else session
        self.seq = 0  # the last sequence number sent; the first message carries 1

    def seal(self, msg: Message, stamp_ns: int) -> bytes:
        """Encode ``msg`` with a fresh header; ``stamp_ns`` is the send time (wall clock, ns)."""
        data = encode(replace(msg, header=Header(self.session, self.seq + 1, stamp_ns)))
        self.seq += 1
        return data
