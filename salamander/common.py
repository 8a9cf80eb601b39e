"""Flags shared by subcommands (one helper per group, like zenoh's common args)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def bounded_float(name: str, lo: float | None = None, hi: float | None = None,
                  lo_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite float in [lo, hi] (or (lo, hi] with ``lo_open``) for flag ``name``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
        too_low = lo is not None and (value <= lo if lo_open else value < lo)
        if too_low or (hi is not None and value > hi):
            left = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(
                f"{name} = {value:g} is out of range; allowed {left}{lo if lo is not None else '-inf'}, "
                f"{hi if hi is not None else 'inf'}]"
            )
        return value

    return parse


def add_robot_args(parser: argparse.ArgumentParser) -> None:
    """--robot: a robot name under hal/description or a path to its robot.yaml."""
    parser.add_argument("--robot", default="salamander",
                        help="robot description name or path to robot.yaml (default: salamander)")


def add_rate_arg(parser: argparse.ArgumentParser, default: float = 200.0) -> None:
    """--rate: the onboard control rate."""
    parser.add_argument("--rate", type=bounded_float("--rate", 10.0, 1000.0), default=default,
                        help=f"control rate in Hz (default {default:g})")
