"""A zenoh session configured for the robot link (used by every process that talks to the robot).

Loopback-only by default: peer mode, multicast scouting off, explicit tcp endpoints, so tests and
the demo never reach beyond 127.0.0.1. zenoh is imported here only, when a session is opened.

Every session caps what zenoh will reassemble at the protocol's largest message (plus zenoh's own
framing), so an oversized sample is dropped by the transport before it costs memory or time in
this process; the protocol's size check is the second line. Shared memory is off because zenoh
hands a same-host sample over through it whole, around the reassembly limit.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from hal.config import bounded, choice
from onboard.protocol.codec import MAX_MESSAGE_BYTES

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: zenoh's framing around one protocol message: key expression (at most ~110 bytes for the
#: longest robot id and body name), encoding, extensions and the batch header.
ZENOH_FRAMING_BYTES = 1024
#: The largest zenoh message a session reassembles: the fragments of a bigger sample are dropped
#: as they arrive, before the sample exists in this process.
TRANSPORT_MAX_BYTES = MAX_MESSAGE_BYTES + ZENOH_FRAMING_BYTES
#: zenoh's largest batch (its default). A sample that fits one batch is never fragmented and
#: reaches the protocol's own size check (at most this many bytes); anything bigger is cut into
#: few, large fragments that are cheap to discard: receiving a 100 MB sample cost the receiver
#: 0.02 s of CPU with this batch size and 0.12 s with a 9 KiB one (zenoh 1.10.2, loopback).
BATCH_BYTES = 65535


@dataclass(frozen=True)
class LinkConfig:
    """zenoh session settings: mode, endpoints to listen on and to connect to."""

    mode: str = choice("peer", ("peer", "client"))
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    multicast_scouting: bool = False
    # zenoh's transport lease; the protocol's payload heartbeat is what the watchdogs use.
    lease_ms: int = bounded(10000, 100, 600000)


def zenoh_config(cfg: LinkConfig) -> Any:
    """A ``zenoh.Config`` for ``cfg``."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    conf.insert_json5("transport/link/tx/lease", json.dumps(cfg.lease_ms))
    # These bound what any peer can make this process buffer, whatever the peer's configuration.
    conf.insert_json5("transport/link/tx/batch_size", json.dumps(BATCH_BYTES))
    conf.insert_json5("transport/link/rx/buffer_size", json.dumps(BATCH_BYTES))
    conf.insert_json5("transport/link/rx/max_message_size", json.dumps(TRANSPORT_MAX_BYTES))
    conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


class Link:
    """One zenoh session with publishers and subscribers declared by key; close() is idempotent."""

    def __init__(self, cfg: LinkConfig) -> None:
        import zenoh

        self.cfg = cfg
        try:
            self.session = zenoh.open(zenoh_config(cfg))
        except Exception as exc:  # zenoh raises its own ZError; say which endpoint failed
            from hal.errors import DriverIOError

            raise DriverIOError(
                f"could not open the zenoh session (listen {cfg.listen}, connect {cfg.connect}): "
                f"{exc}; is another process already listening on that port?"
            ) from exc
        self._publishers: dict[str, Any] = {}
        self._subscribers: list[Any] = []
        self._closed = False

    def publisher(
        self, key: str, urgent: bool = False, must_arrive: bool = False
    ) -> Callable[[bytes], None]:
        """A function that publishes bytes on ``key`` (the publisher is declared once).

        ``urgent`` (commands, heartbeats): express (no batching), REAL_TIME priority.
        ``must_arrive`` (e-stop): block rather than drop under congestion. docs/protocol.md.
        """
        pub = self._publishers.get(key)
        if pub is None:
            import zenoh

            kwargs: dict[str, Any] = {
                "congestion_control": zenoh.CongestionControl.BLOCK
                if must_arrive
                else zenoh.CongestionControl.DROP,
            }
            if urgent:
                kwargs["express"] = True
                kwargs["priority"] = zenoh.Priority.REAL_TIME
            pub = self.session.declare_publisher(key, **kwargs)
            self._publishers[key] = pub
        return pub.put

    def subscribe(self, key: str, callback: Callable[[str, bytes], None]) -> None:
        """Call ``callback(key, payload)`` for every sample on ``key`` (wildcards allowed)."""

        def on_sample(sample: Any) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        self._subscribers.append(self.session.declare_subscriber(key, on_sample))

    def close(self) -> None:
        """Undeclare everything and close the session."""
        if self._closed:
            return
        self._closed = True
        for sub in self._subscribers:
            sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        self.session.close()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
