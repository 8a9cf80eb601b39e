"""`salamander scan --driver can|dynamixel`: which servos answer on the bus, and which do not.

Dynamixel: one broadcast ping, then position, input voltage and temperature of each servo that
answered. CAN: an exit-motor-mode frame (answered with the motor's state, leaves it limp) to
every configured id and every id of ``--ids``, replies collected on each channel's reply id.
Torque stays off. Prints the servos found (id, joint from robot.yaml, model number, firmware,
position, voltage, temperature where the protocol has them), the joints whose servo is missing
and the ids robot.yaml does not know. ``--json`` prints one object::

    {"found": [{"id", "joint", "model_number", "firmware", "bus", "position_rad",
                "voltage_v", "temperature_c"}, ...],
     "missing": [joint names], "unexpected": [ids]}

Exit codes: 0 nothing missing, 1 a joint's servo is missing, 2 bad flags or config, or no bus.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from salamander.common import add_bus_args, add_json_arg, bounded_float, bus_driver_from_args

DEFAULT_CAN_IDS = "1-127"
EXIT_MISSING = 1


def parse_ids(text: str) -> range | tuple[int, ...]:
    """``A-B`` (inclusive) or ``A,B,C``: CAN ids to probe (1..2047)."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            ids: range | tuple[int, ...] = range(lo, hi + 1)
        else:
            ids = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--ids must be A-B or A,B,C (integers), got {text!r}"
        ) from None
    if not ids or min(ids) < 1 or max(ids) > 0x7FF:
        raise argparse.ArgumentTypeError(f"--ids {text!r}: ids must be in 1..2047")
    return ids


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander scan`."""
    parser.epilog = (
        "Torque stays off. Dynamixel: one broadcast ping, then position, input voltage and "
        "temperature of each servo. CAN: an exit-motor-mode frame (answered with the motor's "
        "state, leaves it limp) to every configured id and --ids, replies on each channel's "
        'reply_id. --json prints {"found": [{"id", "joint", "model_number", "firmware", "bus", '
        '"position_rad", "voltage_v", "temperature_c"}], "missing": [joint names], '
        '"unexpected": [ids]}. Exit status: 0 no joint missing, 1 a joint\'s servo is missing, '
        "2 bad flags, config or bus."
    )
    add_bus_args(parser)
    parser.add_argument(
        "--ids",
        type=parse_ids,
        default=parse_ids(DEFAULT_CAN_IDS),
        metavar="RANGE",
        help=f"can: ids to probe besides the configured ones, A-B or A,B,C "
        f"(default {DEFAULT_CAN_IDS}); dynamixel pings all ids at once",
    )
    parser.add_argument(
        "--wait",
        type=bounded_float("--wait", 0.0, 10.0, lo_open=True),
        default=0.05,
        help="can: seconds to collect replies on each channel (default 0.05)",
    )
    add_json_arg(parser, "print one JSON object")


def summarize(robot: Any, found: list[Any]) -> dict[str, Any]:
    """The scan result as the ``--json`` object (pure)."""
    by_id = dict(zip(robot.servo_ids, robot.joint_names, strict=True))
    rows = [
        {
            "id": s.servo_id,
            "joint": by_id.get(s.servo_id),
            "model_number": s.model_number,
            "firmware": s.firmware,
            "bus": s.bus,
            "position_rad": s.position,
            "voltage_v": s.voltage,
            "temperature_c": s.temperature,
        }
        for s in found
    ]
    ids = {s.servo_id for s in found}
    return {
        "found": rows,
        "missing": [n for i, n in by_id.items() if i not in ids],
        "unexpected": sorted(i for i in ids if i not in by_id),
    }


def _text(result: dict[str, Any]) -> str:
    def fmt(value: Any, spec: str) -> str:
        return "-" if value is None else format(value, spec)

    lines = [
        f"{'id':>4}  {'joint':<10} {'bus':<14} {'model':>6} {'fw':>4} {'pos rad':>8} "
        f"{'volt':>5} {'temp':>5}"
    ]
    for r in result["found"]:
        lines.append(
            f"{r['id']:>4}  {r['joint'] or '(unknown)':<10} {r['bus']:<14} "
            f"{fmt(r['model_number'], 'd'):>6} {fmt(r['firmware'], 'd'):>4} "
            f"{fmt(r['position_rad'], '.3f'):>8} {fmt(r['voltage_v'], '.1f'):>5} "
            f"{fmt(r['temperature_c'], '.0f'):>5}"
        )
    lines.append(f"found {len(result['found'])} servo(s)")
    if result["missing"]:
        lines.append(
            "missing (no answer from their servo_id in robot.yaml): "
            + ", ".join(result["missing"])
            + "; check power, wiring, id and baud rate/bitrate"
        )
    if result["unexpected"]:
        lines.append(
            "unexpected ids (not in robot.yaml): "
            + ", ".join(map(str, result["unexpected"]))
            + "; set their id to a joint's servo_id"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Scan the bus and print what answered."""
    driver: Any = bus_driver_from_args(args)
    if args.driver == "can":
        ids = tuple(dict.fromkeys((*driver.robot.servo_ids, *args.ids)))
        found = driver.scan(ids, wait=args.wait)
    else:
        found = driver.scan()
    result = summarize(driver.robot, found)
    print(json.dumps(result) if args.json else _text(result))
    return EXIT_MISSING if result["missing"] else 0
