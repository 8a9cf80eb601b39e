"""`salamander monitor`: print the robot's state stream (one JSON object per line with --json)."""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time

from salamander.common import (
    add_client_args,
    add_json_arg,
    bounded_float,
    client_link_config,
    robot_id_from_args,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander monitor`."""
    add_json_arg(
        parser,
        "one JSON object per state: t (onboard send time, s since the epoch), mode, "
        "mode_reason, cmd_seq, cmd_age_s, measured, applied, clamp_count, rejections, "
        "period_p50_s/p99_s/max_s, overruns, faults, driver, sim_time_s, armed, log_state "
        "(OFF, RECORDING, FAILED), log_records, log_dropped, log_faults, clocks (per peer "
        "session: offset_s = peer clock minus robot clock, uncertainty_s, rtt_s, jumps), seq, "
        "stamp_ns; with --robot-id '*' also robot_id",
    )
    parser.epilog = (
        "--robot-id '*' shows every robot reachable there (e.g. behind a router), each line "
        "prefixed [<robot id>]."
    )
    parser.add_argument(
        "--count", type=int, default=None, metavar="N", help="exit after N states (default: never)"
    )
    parser.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 0.0, 1e7, lo_open=True),
        default=None,
        help="exit after this many seconds (default: never)",
    )
    add_client_args(parser, role="observer")


def format_line(d: dict) -> str:
    """The human-readable one-line summary of a state dict."""
    age = "-" if d["cmd_age_s"] is None else f"{d['cmd_age_s']:.3f}s"
    seq = "-" if d["cmd_seq"] is None else str(d["cmd_seq"])
    rej = sum(d["rejections"].values())
    sim = "" if d["sim_time_s"] is None else f" sim {d['sim_time_s']:.2f}s"
    faults = f" FAULTS: {'; '.join(d['faults'])}" if d["faults"] else ""
    armed = "armed" if d["armed"] else "disarmed"
    logging = "" if d["log_state"] == "OFF" else f" log {d['log_state'].lower()}"
    if d["log_dropped"]:
        logging += f" ({d['log_dropped']} dropped)"
    clocks = "".join(
        f" clock {c['session'][-4:]} {c['offset_s']:+.4f}s±{c['uncertainty_s'] * 1e3:.1f}ms "
        f"rtt {c['rtt_s'] * 1e3:.1f}ms" + (f" JUMPS {c['jumps']}" if c["jumps"] else "")
        for c in d["clocks"]
    )
    return (
        f"{d['t']:.3f} {d['mode']:<9} ({d['mode_reason']}) {armed} cmd {seq} age {age} "
        f"clamp {d['clamp_count']} rej {rej} p99 {d['period_p99_s'] * 1e3:.2f}ms "
        f"overruns {d['overruns']} [{d['driver']}]{sim}{logging}{clocks}{faults}"
    )


def run(args: argparse.Namespace) -> int:
    """Subscribe to the state key and print until --count/--seconds or Ctrl-C."""
    from onboard.service import state_dict
    from wire.link import Link
    from wire.protocol import ProtocolError, State, decode, state_key
    from wire.protocol.keys import PREFIX

    if args.count is not None and args.count < 1:
        print("salamander monitor: error: --count must be >= 1", file=sys.stderr)
        return 2
    # '*' shows every robot reachable there, each line tagged with its robot id.
    every = args.robot_id == "*"
    robot_id = "*" if every else robot_id_from_args(args)
    key = f"{PREFIX}/*/state" if every else state_key(robot_id)
    cfg = client_link_config(args)
    inbox: queue.Queue[tuple[str, bytes]] = queue.Queue()
    received = 0
    with Link(cfg) as link:
        link.subscribe(key, lambda k, payload: inbox.put((k, payload)))
        deadline = None if args.seconds is None else time.monotonic() + args.seconds
        try:
            while args.count is None or received < args.count:
                timeout = None if deadline is None else deadline - time.monotonic()
                if timeout is not None and timeout <= 0.0:
                    break
                try:
                    k, payload = inbox.get(timeout=0.2 if timeout is None else min(timeout, 0.2))
                except queue.Empty:
                    continue
                try:
                    state = decode(payload, State)
                except ProtocolError as exc:
                    print(f"salamander monitor: invalid state message: {exc}", file=sys.stderr)
                    continue
                d = state_dict(state, state.header.stamp_ns * 1e-9)
                if every:
                    d = {"robot_id": k.split("/")[1], **d}
                line = json.dumps(d) if args.json else format_line(d)
                print(f"[{d['robot_id']}] {line}" if every and not args.json else line, flush=True)
                received += 1
        except KeyboardInterrupt:
            return 0
    if received == 0:
        print(
            f"salamander monitor: no state on {key} (connect {cfg.connect}); "
            "is the onboard running, with the same robot id, reachable there?",
            file=sys.stderr,
        )
        return 1
    if args.count is not None and received < args.count:
        return 1
    return 0
