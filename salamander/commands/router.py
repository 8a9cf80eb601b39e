"""`salamander router`: a zenoh router that robots and planners connect to in client mode.

The engine's router mode with the stack's session settings (gossip and multicast scouting off,
message size bounds) and, with ``--secure DIR``, mutual TLS as ``router`` and the same access
control as every other process, so a planner of one robot cannot reach another through it. It
prints ``router ready`` once listening and runs until SIGINT/SIGTERM. Several routers peer by
connecting to each other (``--zenoh-connect``). Like the onboard it refuses a plaintext endpoint
off loopback unless ``--insecure``. Exit codes: 0 stopped, 2 bad flags or keys.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from salamander.common import (
    add_insecure_arg,
    add_zenoh_args,
    bounded_float,
    check_exposure,
    link_config_from_args,
)

READY_LINE = "router ready"
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander router`."""
    add_zenoh_args(parser, role="router")
    add_insecure_arg(parser, "said in its log")
    parser.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="EP",
        help=f"endpoint to listen on (repeatable; default {DEFAULT_LISTEN}; same as "
        "--zenoh-listen)",
    )
    parser.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 0.0, 1e7, lo_open=True),
        default=None,
        help="stop after this many seconds (default: run until SIGINT/SIGTERM)",
    )


def run(args: argparse.Namespace) -> int:
    """Open the router session and wait."""
    import dataclasses

    from wire.link import Link, LinkConfig

    if args.listen:
        args.zenoh_listen = [*(args.zenoh_listen or []), *args.listen]
    if not args.zenoh_listen:
        args.zenoh_listen = [DEFAULT_LISTEN]
    cfg = link_config_from_args(args, LinkConfig())
    cfg = dataclasses.replace(cfg, mode="router")
    check_exposure(cfg)
    stop = threading.Event()
    with Link(cfg) as link:
        previous = {
            s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)
        }
        try:
            security = "plaintext" if link.identity is None else f"mutual TLS as {link.identity}"
            if cfg.security.insecure:
                security += " (--insecure: anyone who reaches it may command every robot)"
            print(READY_LINE, flush=True)
            print(
                f"{READY_LINE}: listen {link.listen}, connect {link.connect}, {security}",
                file=sys.stderr,
                flush=True,
            )
            stop.wait(args.seconds)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    return 0
