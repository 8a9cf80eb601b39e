"""Telemetry: every service records its inputs and outputs to an MCAP file (Foxglove opens it).

Messages are JSON, one channel per kind (``/cmd``, ``/state``, ``/mode``, ``/pose``, ...).
With a :class:`onboard.foxglove_view.FoxgloveView` the same records are also written as
Foxglove's well-known messages (protobuf, schemas registered in the file: frames, the path and
the trajectory as scene entities, joint states, a log of modes and stops), and with a
:class:`onboard.foxglove_live.LiveServer` every channel is served live as well.
Recording can never stop control: :meth:`Recorder.write` only puts the message on a bounded
queue (a full queue drops it and counts the drop) and a thread of its own encodes and writes.
The first write error (disk full, file-size limit, I/O error, permission) turns recording off
for the rest of the run: it is counted, printed on stderr and reported through
:meth:`Recorder.status` (the onboard puts it in State). The file is written without chunking and
flushed every ``flush_s``, so a killed process leaves every record up to the last flush readable
(:func:`wire.log_reader.read_log` reads a file with no footer).
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import math
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from wire.log_reader import read_log
from wire.protocol.messages import LogState

log = logging.getLogger(__name__)

FLUSH_EVERY_S = 0.2
QUEUE_SIZE = 4096
JSON_SCHEMA = ("json", "jsonschema", b'{"type":"object"}')
_CLOSE = object()


class LogError(Exception):
    """The log file cannot be created (names the path and the reason)."""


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


@dataclass(frozen=True)
class RecorderStatus:
    """Recorder state, records written, records dropped (queue full), write faults, last error."""

    state: LogState
    records: int
    dropped: int
    faults: int
    error: str | None = None


def check_log_dir(log_dir: str | Path) -> Path:
    """Create ``log_dir`` if needed and make sure a file can be written there; raises LogError."""
    d = Path(log_dir)
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".salamander-write-test-{threading.get_ident()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise LogError(
            f"log directory {d} is not writable ({reason}); pick another --log directory"
        ) from None
    return d


def _error_text(path: Path, exc: OSError) -> str:
    code = errno.errorcode.get(exc.errno or 0, "error")
    return (
        f"telemetry: writing {path} failed ({code}: {exc.strerror or exc}); "
        "recording is off for the rest of this run"
    )


class RecordSink(Protocol):
    """Where a service writes its log records (:class:`Recorder`, or a test's list)."""

    def write(self, channel: str, message: dict[str, Any], t_ns: int | None = None) -> None:
        """Record ``message`` on ``channel`` at wall-clock ``t_ns`` (now when None); never raises."""


class Recorder:
    """MCAP writer behind a bounded queue, on its own thread; ``write`` never blocks or raises."""

    def __init__(
        self,
        path: str | Path | None,
        profile: str = "salamander",
        *,
        queue_size: int = QUEUE_SIZE,
        flush_s: float = FLUSH_EVERY_S,
        on_fault: Callable[[str], None] | None = None,
        view: Any | None = None,
        live: Any | None = None,
    ) -> None:
        """``path`` None records no file (``live`` only); ``view`` adds the Foxglove messages."""
        from mcap.writer import CompressionType, Writer

        self.path = None if path is None else Path(path)
        self.flush_s = flush_s
        self._on_fault = on_fault
        self.view = view
        self.live = live
        if threading.current_thread() is threading.main_thread():
            # A file-size limit must surface as an EFBIG write error, not kill the controller.
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        self._file: Any = None
        self._writer: Any = None
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._file = self.path.open("wb")
                self._writer = Writer(
                    self._file, use_chunking=False, compression=CompressionType.NONE
                )
                self._writer.start(profile=profile, library="salamander-stack")
                self._schema = self._writer.register_schema(*JSON_SCHEMA)
            except OSError as exc:
                raise LogError(
                    f"cannot create the log file {self.path} ({exc.strerror or exc}); "
                    "pick another --log directory"
                ) from None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, tuple[int, tuple[str, str, bytes]]] = {}  # by message type
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self._state = LogState.RECORDING
        self._records = 0
        self._dropped = 0
        self._faults = 0
        self._error: str | None = None
        self._seq = 0
        self.closed = False
        self._thread = threading.Thread(target=self._run, name="telemetry", daemon=True)
        self._thread.start()

    # --- the control side ----------------------------------------------------------------------
    def write(self, channel: str, message: dict[str, Any], t_ns: int | None = None) -> None:
        """Queue ``message`` for ``channel`` at ``t_ns`` (wall clock ns; now when None)."""
        if self._state is not LogState.RECORDING or self.closed:
            return
        stamp = time.time_ns() if t_ns is None else int(t_ns)
        try:
            self._queue.put_nowait((channel, stamp, message))
        except queue.Full:
            self._dropped += 1

    def status(self) -> RecorderStatus:
        """A snapshot of the recorder's state and counters."""
        return RecorderStatus(self._state, self._records, self._dropped, self._faults, self._error)

    def close(self, timeout_s: float = 5.0) -> None:
        """Write what is queued, the summary, and close the file (idempotent; never raises)."""
        if self.closed:
            return
        self.closed = True
        if not self._thread.is_alive():
            return  # it stopped at a write error; the file is closed already
        # A writer stuck past the timeout is left behind: it is a daemon and dies with the process.
        with contextlib.suppress(queue.Full):
            self._queue.put(_CLOSE, timeout=timeout_s)
        self._thread.join(timeout_s)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- the writer thread ---------------------------------------------------------------------
    def _run(self) -> None:
        last_flush = time.monotonic()
        while True:
            try:
                item = self._queue.get(timeout=self.flush_s)
            except queue.Empty:
                item = None
            try:
                if item is _CLOSE:
                    if self._writer is not None:
                        self._writer.finish()
                        self._file.close()
                    if self.live is not None:
                        self.live.close()
                    return
                if item is not None:
                    self._add_one(*item)
                now = time.monotonic()
                if now - last_flush >= self.flush_s and self._file is not None:
                    self._file.flush()
                    last_flush = now
            except OSError as exc:
                self._fail(exc)
                return

    def _add_one(self, channel: str, stamp: int, message: dict[str, Any]) -> None:
        try:
            data = json.dumps(_jsonable(message), separators=(",", ":")).encode()
        except (TypeError, ValueError) as exc:
            # A record that is not JSON is a bug in its caller; drop it and keep recording.
            self._dropped += 1
            log.error("telemetry: dropped a %s record that is not JSON: %s", channel, exc)
            return
        self._add(channel, stamp, data)
        if self.view is not None:
            self._add_foxglove(channel, stamp, message)

    def _add(self, channel: str, stamp: int, data: bytes) -> None:
        if self.live is not None:
            self.live.publish(channel, JSON_SCHEMA, "json", data, stamp)
        if self._writer is None:
            self._records += 1
            return
        cid = self._channels.get(channel)
        if cid is None:
            cid = self._writer.register_channel(channel, "json", self._schema)
            self._channels[channel] = cid
        self._seq += 1
        self._writer.add_message(cid, stamp, data, stamp, self._seq)
        self._records += 1

    def _add_foxglove(self, channel: str, stamp: int, message: dict[str, Any]) -> None:
        try:
            out = self.view.convert(channel, stamp, message)  # type: ignore[union-attr]
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            self._dropped += 1
            log.error("telemetry: no Foxglove message from a %s record: %s", channel, exc)
            return
        for topic, msg in out:
            kind = type(msg).__name__
            known = self._schemas.get(kind)
            if known is None:
                sch = msg.get_schema()
                spec = (sch.name, sch.encoding, bytes(sch.data))
                sid = self._writer.register_schema(*spec) if self._writer is not None else 0
                known = self._schemas[kind] = (sid, spec)
            sid, spec = known
            data = msg.encode()
            if self.live is not None:
                self.live.publish(topic, spec, spec[1], data, stamp)
            if self._writer is None:
                continue
            cid = self._channels.get(topic)
            if cid is None:
                cid = self._writer.register_channel(topic, spec[1], sid)
                self._channels[topic] = cid
            self._seq += 1
            self._writer.add_message(cid, stamp, data, stamp, self._seq)

    def _fail(self, exc: OSError) -> None:
        text = _error_text(self.path, exc)
        self._error = text
        self._faults += 1
        self._state = LogState.FAILED
        print(f"salamander: {text}", file=sys.stderr, flush=True)
        log.error("%s", text)
        # The buffered tail cannot be written either: the file ends at the last flush.
        with contextlib.suppress(OSError, AttributeError):
            self._file.close()
        if self.live is not None:
            self.live.close()
        if self._on_fault is not None:
            self._on_fault(text)


class RateLimitedCounts:
    """Counts events per key and says when a record is due: the first at once, then at most one
    per ``interval_s`` carrying the count since the previous record (pure: time is an argument).
    """

    def __init__(self, interval_s: float = 1.0) -> None:
        self.interval_s = interval_s
        self._last: dict[Hashable, float] = {}
        self._pending: dict[Hashable, int] = {}

    def add(self, key: Hashable, now: float) -> int | None:
        """Count one event; the number to record now (None: keep counting)."""
        n = self._pending.get(key, 0) + 1
        last = self._last.get(key)
        if last is not None and now - last < self.interval_s:
            self._pending[key] = n
            return None
        self._last[key] = now
        self._pending[key] = 0
        return n

    def pending(self) -> dict[Hashable, int]:
        """Counts not recorded yet, by key (cleared by this call)."""
        out = {k: n for k, n in self._pending.items() if n}
        self._pending.clear()
        return out


__all__ = [
    "FLUSH_EVERY_S",
    "LogError",
    "RateLimitedCounts",
    "Recorder",
    "RecorderStatus",
    "check_log_dir",
    "read_log",
]
