"""A read-only Foxglove WebSocket server serving the same channels a service records.

Built on ``foxglove-sdk``'s server (the Foxglove WebSocket protocol; extra ``foxglove``). It
advertises no capabilities, so clients can subscribe but cannot publish, call services or set
parameters: there is no command channel. Messages are handed to it by the recorder's thread
(:class:`wire.telemetry.Recorder`), never by the control loop; the SDK drops the oldest
message for a client that reads too slowly.
"""

from __future__ import annotations

from typing import Any

from onboard.foxglove_view import INSTALL_HINT, FoxgloveMissingError

DEFAULT_PORT = 8765
JSON_SCHEMA = ("", "jsonschema", b'{"type":"object"}')


class LiveServerError(RuntimeError):
    """The server cannot start (port taken, bad host); names the address and the fix."""


class LiveServer:
    """Foxglove WebSocket server on ``host:port`` (loopback by default; port 0: any free one)."""

    def __init__(
        self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", name: str = "salamander"
    ) -> None:
        try:
            import foxglove
        except ImportError:
            raise FoxgloveMissingError(
                f"--foxglove needs the foxglove-sdk package: {INSTALL_HINT}"
            ) from None
        self._fg = foxglove
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self._context
            )
        except (RuntimeError, OSError, ValueError) as exc:
            raise LiveServerError(
                f"cannot serve Foxglove on {host}:{port} ({exc}); pick another --foxglove port"
            ) from None
        self.host = host
        self._channels: dict[str, Any] = {}
        self.closed = False

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    @property
    def url(self) -> str:
        """The address to open in Foxglove (Open connection -> Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def publish(
        self, topic: str, schema: tuple[str, str, bytes], encoding: str, data: bytes, t_ns: int
    ) -> None:
        """Send ``data`` on ``topic`` (advertised with ``schema`` = (name, encoding, data) on first use)."""
        ch = self._channels.get(topic)
        if ch is None:
            name, schema_encoding, schema_data = schema
            ch = self._fg.Channel(
                topic,
                message_encoding=encoding,
                schema=self._fg.Schema(
                    name=name or topic, encoding=schema_encoding, data=schema_data
                ),
                context=self._context,
            )
            self._channels[topic] = ch
        ch.log(data, log_time=t_ns)

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if not self.closed:
            self.closed = True
            self._server.stop()
