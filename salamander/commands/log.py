"""`salamander log info FILE`: channels, message counts and time span of an MCAP log;
`salamander log export FILE --csv DIR`: one CSV per JSON channel, nested fields flattened.

Reads with the project's own reader (``wire.log_reader``), so a file cut off by a crash or a
full disk reads up to its last flush; ``complete`` says whether the file was closed properly.
Exit 0 when the file reads, 2 when it is missing or not an MCAP log (or the CSV directory
cannot be written).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from salamander.common import add_json_arg


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander log`."""
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    info = sub.add_parser(
        "info",
        help="channels, message counts and time span of a log",
        description="Print the channels of an MCAP log with their message counts, the time "
        "span of the messages and whether the file was closed (complete) or cut off (read up "
        "to its last flush). Exit 2 if FILE is missing or not an MCAP log.",
    )
    info.add_argument("file", metavar="FILE", help="an .mcap file written by a salamander service")
    add_json_arg(
        info,
        "one JSON object: path, complete, messages, channels {name: count}, first_ns, "
        "last_ns, span_s",
    )

    export = sub.add_parser(
        "export",
        help="write the JSON channels of a log as CSV files",
        description="Write one CSV file per JSON channel of an MCAP log into DIR "
        "(/state -> DIR/state.csv): a log_time_ns column, then every field; nested fields are "
        "flattened with dots (onboard_clock.offset_s) and lists get an index (measured.0 .. "
        "measured.18). The Foxglove channels (protobuf) are left out. Exit 2 if FILE is missing "
        "or not an MCAP log, or DIR cannot be written.",
    )
    export.add_argument(
        "file", metavar="FILE", help="an .mcap file written by a salamander service"
    )
    export.add_argument("--csv", required=True, metavar="DIR", help="directory for the CSV files")
    export.add_argument(
        "--channel",
        action="append",
        default=None,
        metavar="NAME",
        help="export only this channel (repeatable, e.g. --channel /cmd --channel /mocap)",
    )


def _utc(ns: int | None) -> str:
    if ns is None:
        return "-"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ns / 1e9)) + f".{ns % 10**9 // 10**6:03d}"


def run(args: argparse.Namespace) -> int:
    """Summarise or export the log."""
    from wire.log_reader import LogReadError, log_info

    if args.log_command == "export":
        from wire.log_reader import export_csv

        try:
            written = export_csv(args.file, args.csv, args.channel)
        except LogReadError as exc:
            print(f"salamander log: error: {exc}", file=sys.stderr)
            return 2
        for path, rows in written.items():
            print(f"{path}  {rows} rows")
        return 0

    try:
        info = log_info(args.file)
    except LogReadError as exc:
        print(f"salamander log: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info.as_dict()), flush=True)
        return 0
    state = "complete" if info.complete else "cut off (read up to the last flush)"
    print(f"{info.path}: {state}")
    print(
        f"{info.messages} messages, {info.span_s:.3f} s: {_utc(info.first_ns)} .. {_utc(info.last_ns)} UTC"
    )
    width = max((len(c) for c in info.channels), default=0)
    for channel, n in sorted(info.channels.items()):
        print(f"  {channel:<{width}}  {n}")
    return 0
