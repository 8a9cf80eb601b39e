"""Telemetry: every service records its inputs and outputs to an MCAP file (Foxglove opens it).

Messages are JSON, one channel per kind (``/cmd``, ``/state``, ``/mode``, ``/pose``, ...). The file
is written without chunking and flushed often, so a killed process leaves every record up to the
last flush readable (:func:`read_log` reads a file with no footer).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

FLUSH_EVERY_S = 0.2


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN/inf; a null says "not a number" unambiguously
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


class Recorder:
    """Append-only MCAP writer with a JSON channel per message kind; thread-safe."""

    def __init__(self, path: str | Path, profile: str = "salamander") -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile=profile, library="salamander-stack")
        self._schema = self._writer.register_schema("json", "jsonschema", b'{"type": "object"}')
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self._seq = 0
        self.closed = False

    def write(self, channel: str, message: dict[str, Any], t_ns: int | None = None) -> None:
        """Record ``message`` on ``channel`` at ``t_ns`` (wall clock ns; now when None)."""
        stamp = time.time_ns() if t_ns is None else int(t_ns)
        data = json.dumps(_jsonable(message), separators=(",", ":")).encode()
        with self._lock:
            if self.closed:
                return
            cid = self._channels.get(channel)
            if cid is None:
                cid = self._writer.register_channel(channel, "json", self._schema)
                self._channels[channel] = cid
            self._seq += 1
            self._writer.add_message(cid, stamp, data, stamp, self._seq)
            now = time.monotonic()
            if now - self._last_flush > FLUSH_EVERY_S:
                self._file.flush()
                self._last_flush = now

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            self._writer.finish()
            self._file.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | Path) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Yield (channel, log_time_ns, message) from an MCAP log, including one cut short by a kill."""
    from mcap.exceptions import McapError
    from mcap.reader import StreamReader
    from mcap.records import Channel, Message

    channels: dict[int, str] = {}
    with Path(path).open("rb") as f:
        reader = StreamReader(f, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    yield channels[record.channel_id], record.log_time, json.loads(record.data)
        except (McapError, EOFError, ValueError):
            return  # the tail written when the process died is incomplete: stop there
