"""`salamander estop [--reset]`: latch the onboard e-stop, or release it.

The request is repeated until the onboard's state confirms it (ESTOP latched, or out of ESTOP
after a reset) or ``--timeout`` passes. Exit 0 when confirmed, 1 otherwise. The onboard applies an
e-stop whatever this host's clock says. A reset (and `salamander arm`) is aged by the onboard
through its estimate of this host's clock, so those requests first exchange heartbeats with the
onboard (``wire.clock_exchange``) and keep sending them while they wait. A reset leaves the
robot standing disarmed (`salamander arm` lets it walk again).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from salamander.common import add_client_args, bounded_float, client_link_config, robot_id_from_args

RESEND_PERIOD_S = 0.05


def add_request_arguments(parser: argparse.ArgumentParser) -> None:
    """--timeout and the link flags, shared by `salamander estop` and `salamander arm`."""
    parser.add_argument(
        "--timeout",
        type=bounded_float("--timeout", 0.0, 60.0, lo_open=True),
        default=3.0,
        help="give up after this many seconds without confirmation (default 3)",
    )
    add_client_args(parser)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander estop`."""
    parser.add_argument(
        "--reset",
        action="store_true",
        help="release a latched e-stop (or a cleared fault); the robot then stands disarmed",
    )
    add_request_arguments(parser)


def send_until_confirmed(
    args: argparse.Namespace,
    action_name: str,
    confirmed: Callable[[Any], bool],
    command: str,
    hint: str = "",
) -> int:
    """Publish EStop(``action_name``) every RESEND_PERIOD_S until a State satisfies ``confirmed``.

    Every action but ESTOP is aged by the onboard, so it first syncs this host's clock with it.
    Returns the exit status: 0 confirmed, 1 not confirmed within ``args.timeout``.
    """
    from wire.clock_exchange import ClockExchange
    from wire.link import Link
    from wire.protocol import (
        EStop,
        EStopAction,
        ProtocolError,
        Sender,
        State,
        decode,
        estop_key,
        state_key,
    )

    robot_id = robot_id_from_args(args)
    action = EStopAction[action_name]
    latest: list[State] = []
    seen = threading.Event()

    def on_state(_key: str, payload: bytes) -> None:
        try:
            latest[:] = [decode(payload, State)]
        except ProtocolError:
            return
        seen.set()

    sender = Sender()
    with Link(client_link_config(args)) as link:
        link.subscribe(state_key(robot_id), on_state)
        publish = link.publisher(estop_key(robot_id), urgent=True, must_arrive=True)
        deadline = time.monotonic() + args.timeout
        clock = None
        if action is not EStopAction.ESTOP:
            clock = ClockExchange(link, robot_id, sender)
            clock.sync(max(deadline - time.monotonic() - 2 * RESEND_PERIOD_S, 0.0))
        sent = 0
        while time.monotonic() < deadline:
            publish(sender.seal(EStop(action), time.time_ns()))
            if clock is not None:
                clock.send_heartbeat()
            sent += 1
            time.sleep(RESEND_PERIOD_S)
            # The second send onwards: a state from before the first request cannot confirm it.
            if sent > 1 and latest and confirmed(latest[0]):
                state = latest[0]
                print(
                    f"{command} confirmed: mode {state.mode.name} ({state.mode_reason})"
                    + _clock_text(clock)
                )
                return 0
    if not seen.is_set():
        print(
            f"salamander {command}: {action.name} sent {sent} times but no state came on "
            f"{state_key(robot_id)}; is the onboard running and reachable?",
            file=sys.stderr,
        )
    else:
        state = latest[0]
        print(
            f"salamander {command}: {action.name} not confirmed; onboard mode is "
            f"{state.mode.name} ({state.mode_reason}){hint}",
            file=sys.stderr,
        )
    return 1


def run(args: argparse.Namespace) -> int:
    """Send EStop(ESTOP) or EStop(RESET) until the state stream confirms it."""
    from wire.protocol import Mode

    if args.reset:
        return send_until_confirmed(
            args, "RESET", lambda s: s.mode not in (Mode.ESTOP, Mode.FAULT), "reset"
        )
    return send_until_confirmed(args, "ESTOP", lambda s: s.mode is Mode.ESTOP, "estop")


def _clock_text(clock: object) -> str:
    est = None if clock is None else clock.estimate()  # type: ignore[attr-defined]
    if est is None:
        return ""
    return (
        f"; robot clock {est.offset_ns / 1e9:+.6f} s ± {est.uncertainty_ns / 1e9:.6f} s "
        "from this host"
    )
