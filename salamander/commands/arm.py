"""`salamander arm`: arm the robot, the operator's deliberate act that lets it walk.

The robot starts disarmed and is disarmed again by every reset of an e-stop or a fault (and by a
SAFE_STOP whose cause is configured ``arm``): it stands and ignores walking commands until armed.
The request is repeated until the onboard's state confirms it or ``--timeout`` passes. Exit 0 when
armed, 1 otherwise (an e-stop or a fault must be reset first: `salamander estop --reset`).
"""

from __future__ import annotations

import argparse

from salamander.commands.estop import add_request_arguments, send_until_confirmed


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander arm` (the same link flags as `salamander estop`)."""
    add_request_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Send EStop(ARM) until the state stream shows the robot armed."""
    from wire.protocol import Mode

    def armed(state: object) -> bool:
        return state.armed and state.mode not in (Mode.ESTOP, Mode.FAULT)  # type: ignore[attr-defined]

    return send_until_confirmed(
        args,
        "ARM",
        armed,
        "arm",
        hint="; reset an e-stop or a fault first (salamander estop --reset)",
    )
