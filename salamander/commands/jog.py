"""`salamander jog JOINT --by RAD | --to RAD --driver can|dynamixel`: move one joint, gently.

Torque goes on for that joint only (the others stay limp). It moves from where it is to the goal
at ``--speed`` times its rate limit along the same clamp as every write, inside its limits, then
releases it (``--then release``, default) or holds it (``--then hold``) for ``--hold-seconds``
or until Ctrl-C. A goal outside the joint's limits is refused. Prints where the joint ended.
Exit codes: 0 done, 2 bad flags, config or a bus fault.
"""

from __future__ import annotations

import argparse
import math
import signal
from types import FrameType
from typing import Any

import numpy as np

from salamander.common import UsageError, add_bus_args, bounded_float, bus_driver_from_args

SETTLE_RAD = 0.01  # the move is done once the joint is this close to the goal
SETTLE_TIMEOUT_S = 2.0  # extra time allowed after the planned move


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander jog`."""
    parser.epilog = (
        "Torque goes on for JOINT only; the other joints stay limp. The joint moves from where it "
        "is to the goal at --speed times its rate limit, inside its limits (a goal outside them "
        "is refused), then is released or held. Prints start, end and goal. Exit status: 0 done, "
        "2 bad flags, config, unknown joint, goal outside the limits or a bus fault."
    )
    parser.add_argument("joint", help="joint name from robot.yaml, e.g. LF_knee")
    goal = parser.add_mutually_exclusive_group(required=True)
    goal.add_argument(
        "--by", type=bounded_float("--by", -6.3, 6.3), metavar="RAD", help="move by RAD"
    )
    goal.add_argument(
        "--to", type=bounded_float("--to", -6.3, 6.3), metavar="RAD", help="move to RAD"
    )
    parser.add_argument(
        "--speed",
        type=bounded_float("--speed", 0.0, 1.0, lo_open=True),
        default=0.2,
        help="fraction of the joint's rate limit (max_speed in robot.yaml), default 0.2",
    )
    parser.add_argument(
        "--then",
        choices=("release", "hold"),
        default="release",
        help="after the move: release (torque off, default) or hold the position",
    )
    parser.add_argument(
        "--hold-seconds",
        type=bounded_float("--hold-seconds", 0.0, 1e6),
        default=None,
        help="with --then hold: hold this long, then release (default: until Ctrl-C)",
    )
    add_bus_args(parser)


def run(args: argparse.Namespace) -> int:
    """Open the bus, move the joint, hold or release it, close."""
    from wire.clock import RealClock

    driver: Any = bus_driver_from_args(args)
    robot = driver.robot
    if args.joint not in robot.joint_names:
        raise UsageError(f"unknown joint {args.joint!r}; joints: {', '.join(robot.joint_names)}")
    j = robot.index(args.joint)
    lo, hi = float(robot.lower[j]), float(robot.upper[j])
    stop = {"now": False}

    def on_signal(_signum: int, _frame: FrameType | None) -> None:
        stop["now"] = True

    previous = signal.signal(signal.SIGINT, on_signal)
    try:
        with driver:
            start = float(driver.read_state().position[j])
            goal = start + args.by if args.by is not None else args.to
            if not lo <= goal <= hi:
                raise UsageError(
                    f"goal {goal:.4f} rad for {args.joint} is outside its limits "
                    f"[{lo:g}, {hi:g}] rad (robot.yaml); choose --to inside them"
                )
            driver.enable(joints=(args.joint,))
            speed = args.speed * float(robot.max_speed[j])
            clock = RealClock(driver.period)
            clock.start()
            target = driver.last_target
            position = start
            budget = abs(goal - target[j]) / speed + SETTLE_TIMEOUT_S
            t = 0.0
            while not stop["now"] and t < budget:
                t = clock.tick()
                step = speed * driver.period
                target[j] = target[j] + float(np.clip(goal - target[j], -step, step))
                state = driver.read_state()
                # The limp joints' targets follow them, so nothing pulls on them later.
                limp = ~driver.torque_mask
                target[limp] = state.position[limp]
                target = driver.write_targets(target)
                position = float(state.position[j])
                if target[j] == goal and abs(position - goal) <= SETTLE_RAD:
                    break
            if args.then == "hold":
                held_until = math.inf if args.hold_seconds is None else t + args.hold_seconds
                while not stop["now"] and t < held_until:
                    t = clock.tick()
                    state = driver.read_state()
                    target[~driver.torque_mask] = state.position[~driver.torque_mask]
                    target = driver.write_targets(target)
                    position = float(state.position[j])
            driver.disable()
    finally:
        signal.signal(signal.SIGINT, previous)
    print(f"{args.joint}: {start:.4f} -> {position:.4f} rad (goal {goal:.4f}); torque off")
    return 0
