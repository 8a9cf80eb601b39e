"""A zenoh session configured for the robot link (used by every process that talks to the robot).

Loopback-only by default: peer mode, multicast and gossip scouting off, explicit tcp endpoints,
so tests and the demo never reach beyond 127.0.0.1 and a session only ever uses the endpoints it
is given. zenoh is imported here only, when a session is opened.

With ``security.dir`` set the session is a secure one (:mod:`wire.security`): mutual TLS as
one identity of the keys directory, ``tls/`` endpoints, zenoh's ACL built from the directory's
roster, and every sample published under the sender's name (``<key>/<identity>``); subscribers
then receive the protocol key and the authenticated sender separately.

Every session caps what zenoh will reassemble at the protocol's largest message (plus zenoh's own
framing), so an oversized sample is dropped by the transport before it costs memory or time in
this process; the protocol's size check is the second line. Shared memory is off because zenoh
hands a same-host sample over through it whole, around the reassembly limit.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from typedconfig.fields import ConfigError, bounded, choice
from wire.protocol.codec import MAX_MESSAGE_BYTES
from wire.security import (
    SecurityConfig,
    SecurityError,
    acl_config,
    roster,
    sender_key,
    split_sender,
    tls_endpoints,
    tls_settings,
)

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


class LinkError(OSError):
    """The zenoh session could not be opened; names the endpoints and the likely cause."""


@dataclass(frozen=True)
class LinkConfig:
    """zenoh session settings: mode, endpoints to listen on and to connect to."""

    mode: str = choice("peer", ("peer", "client", "router"))
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    multicast_scouting: bool = False
    # zenoh's transport lease; the protocol's payload heartbeat is what the watchdogs use.
    lease_ms: int = bounded(10000, 100, 600000)
    security: SecurityConfig = field(default_factory=SecurityConfig)


@dataclass(frozen=True)
class SessionPlan:
    """What a LinkConfig resolves to: endpoints, the identity (None: plaintext) and the zenoh
    config entries (path -> JSON value)."""

    listen: list[str]
    connect: list[str]
    identity: str | None
    entries: dict[str, Any]


def session_plan(cfg: LinkConfig, default_identity: str | None = None) -> SessionPlan:
    """Resolve ``cfg`` (raises SecurityError for a bad keys directory, identity or endpoint)."""
    sec = cfg.security
    entries: dict[str, Any] = {
        "mode": cfg.mode,
        "scouting/multicast/enabled": cfg.multicast_scouting,
        # Gossip would connect this session to peers it learns of from others.
        "scouting/gossip/enabled": False,
        "transport/link/tx/lease": cfg.lease_ms,
        # These bound what any peer can make this process buffer, whatever its configuration.
        "transport/link/tx/batch_size": BATCH_BYTES,
        "transport/link/rx/buffer_size": BATCH_BYTES,
        "transport/link/rx/max_message_size": TRANSPORT_MAX_BYTES,
        "transport/shared_memory/enabled": False,
    }
    if sec.dir is None:
        listen, connect, identity = list(cfg.listen), list(cfg.connect), None
    else:
        identity = sec.identity or default_identity
        if identity is None:
            raise SecurityError(
                f"a secure link needs an identity from {sec.dir}: pass --identity NAME "
                "(or link.security.identity)"
            )
        listen = tls_endpoints(list(cfg.listen), "listen")
        connect = tls_endpoints(list(cfg.connect), "connect")
        names = roster(sec.dir)
        if identity not in names:
            raise SecurityError(
                f"identity {identity!r} has no certificate in {sec.dir} (there: "
                f"{', '.join(names) or 'none'}); `salamander keys add` makes one"
            )
        entries.update(tls_settings(sec.dir, identity))
        entries["access_control"] = acl_config(names)
    entries["listen/endpoints"] = listen
    entries["connect/endpoints"] = connect
    return SessionPlan(listen, connect, identity, entries)


def zenoh_config(cfg: LinkConfig, default_identity: str | None = None) -> Any:
    """A ``zenoh.Config`` for ``cfg``."""
    return _config(session_plan(cfg, default_identity))


def _config(plan: SessionPlan) -> Any:
    import zenoh

    conf = zenoh.Config()
    for path, value in plan.entries.items():
        conf.insert_json5(path, json.dumps(value))
    return conf


class Link:
    """One zenoh session with publishers and subscribers declared by key; close() is idempotent.

    ``identity`` is the default identity of the process's role for a secure ``cfg`` (robot-<id>,
    planner-<id>, operator, observer, router); ``cfg.security.identity`` overrides it.
    """

    def __init__(self, cfg: LinkConfig, identity: str | None = None) -> None:
        import zenoh

        self.cfg = cfg
        try:
            plan = session_plan(cfg, identity)
            conf = _config(plan)
        except SecurityError as exc:
            raise ConfigError("link.security", "", str(exc)) from None
        #: the authenticated name this session publishes under (None: a plaintext session)
        self.identity = plan.identity
        self.listen, self.connect = plan.listen, plan.connect
        try:
            self.session = zenoh.open(conf)
        except Exception as exc:  # zenoh raises its own ZError; say which endpoint failed
            hint = (
                "is another process already listening on that port?"
                if self.identity is None
                else "is the other side secure too, with a certificate from the same CA?"
            )
            raise LinkError(
                f"could not open the zenoh session (listen {plan.listen}, connect "
                f"{plan.connect}): {exc}; {hint}"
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
            wire = key if self.identity is None else sender_key(key, self.identity)
            pub = self.session.declare_publisher(wire, **kwargs)
            self._publishers[key] = pub
        return pub.put

    def subscribe(self, key: str, callback: Callable[[str, bytes], None]) -> None:
        """Call ``callback(key, payload)`` for every sample on ``key`` (wildcards allowed); in a
        secure session ``key`` is the protocol key, without the sender's name."""
        self.subscribe_from(key, lambda k, payload, _sender: callback(k, payload))

    def subscribe_from(self, key: str, callback: Callable[[str, bytes, str | None], None]) -> None:
        """Call ``callback(key, payload, sender)`` for every sample on ``key``: ``sender`` is the
        authenticated identity that published it (None in a plaintext session)."""
        if self.identity is None:

            def on_sample(sample: Any) -> None:
                callback(str(sample.key_expr), sample.payload.to_bytes(), None)

            self._subscribers.append(self.session.declare_subscriber(key, on_sample))
            return

        def on_secure(sample: Any) -> None:
            base, sender = split_sender(str(sample.key_expr))
            callback(base, sample.payload.to_bytes(), sender)

        self._subscribers.append(self.session.declare_subscriber(f"{key}/*", on_secure))

    def close(self) -> None:
        """Undeclare everything and close the session."""
        if self._closed:
            return
        self._closed = True
        for entity in (*self._subscribers, *self._publishers.values()):
            _undeclare(entity)
        self.session.close()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _undeclare(entity: Any, attempts: int = 200) -> None:
    """Undeclare a publisher or subscriber that another thread may be using this instant.

    The binding refuses an undeclare while a ``put`` on the same publisher is running in another
    thread ("Already borrowed"): wait for that call to return. Past ``attempts`` ms the entity is
    left to ``session.close()``, which undeclares whatever is left.
    """
    for _ in range(attempts):
        try:
            entity.undeclare()
            return
        except RuntimeError as exc:
            if "borrowed" not in str(exc):
                raise
            time.sleep(0.001)
