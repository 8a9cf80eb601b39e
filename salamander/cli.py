"""`salamander` console command: dispatches to subcommands, importing each one lazily.

Each subcommand lives in ``salamander/commands/<name>.py`` with ``add_arguments(parser)`` and
``run(args) -> int``; only the chosen one is imported, so ``salamander onboard`` never loads
onnxruntime or torch.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from hal.errors import HalError
from salamander.common import UsageError
from typedconfig import ConfigError
from wire.link import LinkError

# name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "walk": ("salamander.commands.walk", "walk open loop on the simulated robot and print metrics"),
    "eval": ("salamander.commands.eval", "closed-loop path following in lockstep simulation"),
    "onboard": ("salamander.commands.onboard", "run the onboard service (locomotion + HAL)"),
    "offboard": ("salamander.commands.offboard", "run the offboard planner (mocap + policy)"),
    "demo": ("salamander.commands.demo", "onboard + offboard as processes over zenoh on loopback"),
    "monitor": ("salamander.commands.monitor", "print the robot's state stream"),
    "log": ("salamander.commands.log", "inspect an MCAP log (also one cut off by a crash)"),
    "replay": (
        "salamander.commands.replay",
        "replay a log's commands on the simulated robot and compare the paths",
    ),
    "teleop": ("salamander.commands.teleop", "drive the robot from the keyboard"),
    "estop": ("salamander.commands.estop", "send an emergency stop, or reset one"),
    "arm": (
        "salamander.commands.arm",
        "arm the robot so that it may walk (after start-up or a reset)",
    ),
    "keys": ("salamander.commands.keys", "make the CA and certificates of a secure link"),
    "router": ("salamander.commands.router", "run a zenoh router that robots and planners join"),
    "train": ("salamander.commands.train", "train SAC or SAC-IC in MuJoCo and export to ONNX"),
    "results": ("salamander.commands.results", "regenerate docs/results.md and its plots"),
    "calibrate": ("salamander.commands.calibrate", "calibration procedures"),
    "doctor": ("salamander.commands.doctor", "check what a first robot bring-up needs"),
    "scan": ("salamander.commands.scan", "list the servos that answer on a bus"),
    "jog": ("salamander.commands.jog", "move one joint gently, torque on for it only"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; with ``only`` set, just that subcommand's module is imported."""
    parser = argparse.ArgumentParser(
        prog="salamander", description="Salamander robot stack: HAL, onboard, offboard, training."
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if only == name:
            module = importlib.import_module(module_name)
            module.add_arguments(sp)
            sp.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if a in SUBCOMMANDS), None)
    parser = build_parser(chosen)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        return int(args._run(args) or 0)
    except (HalError, ConfigError, LinkError, UsageError) as exc:
        print(f"salamander {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
