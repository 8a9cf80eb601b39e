"""`salamander estop [--reset]`: latch the onboard e-stop, or release it.

The request is repeated until the onboard's state confirms it (ESTOP latched, or out of ESTOP
after a reset) or ``--timeout`` passes. Exit 0 when confirmed, 1 otherwise. A reset is aged by
the onboard through its estimate of this host's clock, so ``--reset`` first exchanges heartbeats
with the onboard (``onboard.clock_exchange``) and keeps sending them while it waits.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from salamander.common import add_client_args, bounded_float, client_link_config, robot_id_from_args

RESEND_PERIOD_S = 0.05


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander estop`."""
    parser.add_argument(
        "--reset", action="store_true", help="release a latched e-stop (or a cleared fault)"
    )
    parser.add_argument(
        "--timeout",
        type=bounded_float("--timeout", 0.0, 60.0, lo_open=True),
        default=3.0,
        help="give up after this many seconds without confirmation (default 3)",
    )
    add_client_args(parser)


def run(args: argparse.Namespace) -> int:
    """Send EStop(ESTOP) or EStop(RESET) until the state stream confirms it."""
    from onboard.clock_exchange import ClockExchange
    from onboard.link import Link
    from onboard.protocol import (
        EStop,
        EStopAction,
        Mode,
        ProtocolError,
        Sender,
        State,
        decode,
        estop_key,
        state_key,
    )

    robot_id = robot_id_from_args(args)
    action = EStopAction.RESET if args.reset else EStopAction.ESTOP
    latest: list[State] = []
    seen = threading.Event()

    def on_state(_key: str, payload: bytes) -> None:
        try:
            latest[:] = [decode(payload, State)]
        except ProtocolError:
            return
        seen.set()

    def confirmed() -> bool:
        if not latest:
            return False
        mode = latest[0].mode
        if action is EStopAction.ESTOP:
            return mode is Mode.ESTOP
        return mode not in (Mode.ESTOP, Mode.FAULT)

    sender = Sender()
    with Link(client_link_config(args)) as link:
        link.subscribe(state_key(robot_id), on_state)
        publish = link.publisher(estop_key(robot_id), urgent=True, must_arrive=True)
        deadline = time.monotonic() + args.timeout
        clock = None
        if action is EStopAction.RESET:
            clock = ClockExchange(link, robot_id, sender)
            clock.sync(max(deadline - time.monotonic() - 2 * RESEND_PERIOD_S, 0.0))
        sent = 0
        while time.monotonic() < deadline:
            publish(sender.seal(EStop(action), time.time_ns()))
            if clock is not None:
                clock.send_heartbeat()
            sent += 1
            time.sleep(RESEND_PERIOD_S)
            if sent > 1 and confirmed():
                mode = latest[0]
                print(
                    f"{action.name.lower()} confirmed: mode {mode.mode.name} ({mode.mode_reason})"
                    + _clock_text(clock)
                )
                return 0
    if not seen.is_set():
        print(
            f"salamander estop: {action.name} sent {sent} times but no state came on "
            f"{state_key(robot_id)}; is the onboard running and reachable?",
            file=sys.stderr,
        )
    else:
        print(
            f"salamander estop: {action.name} not confirmed; onboard mode is "
            f"{latest[0].mode.name} ({latest[0].mode_reason})",
            file=sys.stderr,
        )
    return 1


def _clock_text(clock: object) -> str:
    est = None if clock is None else clock.estimate()  # type: ignore[attr-defined]
    if est is None:
        return ""
    return (
        f"; robot clock {est.offset_ns / 1e9:+.6f} s ± {est.uncertainty_ns / 1e9:.6f} s "
        "from this host"
    )
