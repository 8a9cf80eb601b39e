"""Reading the services' MCAP logs, including a file cut off by a crash (up to its last flush)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class LogReadError(Exception):
    """The file is missing or is not an MCAP log (names the path and the reason)."""


def _records(path: Path) -> Iterator[Any]:
    from mcap.exceptions import McapError
    from mcap.reader import StreamReader

    try:
        f = path.open("rb")
    except OSError as exc:
        raise LogReadError(f"cannot open the log {path}: {exc.strerror or exc}") from None
    with f:
        reader = StreamReader(f, skip_magic=False)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError) as exc:
            if f.tell() <= 8:
                raise LogReadError(f"{path} is not an MCAP log ({exc})") from None
            return  # the tail written when the process died is incomplete: stop there


def read_log(path: str | Path) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """Yield (channel, log_time_ns, message) of the JSON channels of an MCAP log, including one
    cut short by a kill (the Foxglove channels beside them are protobuf: see :func:`log_info`)."""
    from mcap.records import Channel, Message

    channels: dict[int, str] = {}
    for record in _records(Path(path)):
        if isinstance(record, Channel):
            if record.message_encoding == "json":
                channels[record.id] = record.topic
        elif isinstance(record, Message) and record.channel_id in channels:
            yield channels[record.channel_id], record.log_time, json.loads(record.data)


@dataclass
class LogInfo:
    """What a log holds: messages per channel, the time span (ns), and whether it was closed."""

    path: Path
    channels: dict[str, int] = field(default_factory=dict)
    first_ns: int | None = None
    last_ns: int | None = None
    complete: bool = False

    @property
    def messages(self) -> int:
        """Messages over all channels."""
        return sum(self.channels.values())

    @property
    def span_s(self) -> float:
        """Seconds from the first to the last message (0 with fewer than two)."""
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / 1e9

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (what ``salamander log info --json`` prints)."""
        return {
            "path": str(self.path),
            "complete": self.complete,
            "messages": self.messages,
            "channels": dict(self.channels),
            "first_ns": self.first_ns,
            "last_ns": self.last_ns,
            "span_s": self.span_s,
        }


def log_info(path: str | Path) -> LogInfo:
    """Channels, message counts and time span of a log; ``complete`` is False for a cut file."""
    from mcap.records import Channel, Footer, Message

    info = LogInfo(Path(path))
    topics: dict[int, str] = {}
    for record in _records(info.path):
        if isinstance(record, Channel):
            topics[record.id] = record.topic
            info.channels.setdefault(record.topic, 0)
        elif isinstance(record, Message):
            topic = topics.get(record.channel_id, f"channel {record.channel_id}")
            info.channels[topic] = info.channels.get(topic, 0) + 1
            t = record.log_time
            info.first_ns = t if info.first_ns is None else min(info.first_ns, t)
            info.last_ns = t if info.last_ns is None else max(info.last_ns, t)
        elif isinstance(record, Footer):
            info.complete = True
    return info


def flatten(record: Any, prefix: str = "") -> dict[str, Any]:
    """A nested JSON record as one level: ``a.b`` for mappings, ``a.0`` for lists (pure)."""
    out: dict[str, Any] = {}
    if isinstance(record, dict):
        for k, v in record.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(record, list | tuple):
        for i, v in enumerate(record):
            out.update(flatten(v, f"{prefix}.{i}" if prefix else str(i)))
    else:
        out[prefix or "value"] = record
    return out


def export_csv(
    path: str | Path, out_dir: str | Path, channels: list[str] | None = None
) -> dict[str, int]:
    """One CSV per JSON channel of the log in ``out_dir``; {file: rows}. Columns are the union
    of the fields seen on that channel, in order of first appearance."""
    import csv

    rows: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    for channel, t_ns, msg in read_log(path):
        if channels is None or channel in channels:
            rows.setdefault(channel, []).append((t_ns, flatten(msg)))
    d = Path(out_dir)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LogReadError(
            f"cannot create {d}: {exc.strerror or exc}; pick another --csv directory"
        ) from None
    written: dict[str, int] = {}
    for channel, items in rows.items():
        columns: dict[str, None] = {}
        for _, flat in items:
            columns.update(dict.fromkeys(flat))
        name = channel.strip("/").replace("/", "_") or "root"
        target = d / f"{name}.csv"
        try:
            with target.open("w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["log_time_ns", *columns])
                for t_ns, flat in items:
                    w.writerow([t_ns, *(flat.get(c, "") for c in columns)])
        except OSError as exc:
            raise LogReadError(f"cannot write {target}: {exc.strerror or exc}") from None
        written[str(target)] = len(items)
    return written
