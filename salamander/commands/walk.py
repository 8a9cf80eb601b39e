"""`salamander walk`: open-loop walking on the simulated robot, in lockstep, with metrics."""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import TYPE_CHECKING

import numpy as np

from salamander.common import UsageError, add_json_arg, add_rate_arg, add_robot_args, bounded_float
from salamander.progress import Progress, bar_text, clock_text, eta_text, table

if TYPE_CHECKING:
    from hal.robot import RobotDescription
    from onboard.locomotion.config import LocomotionConfig
    from wire.command import LocomotionCommand

#: Physical contacts are costlier to read than positions: sample them at 50 Hz.
CONTACT_EVERY = 4
#: Simulated seconds per compiled call: the progress line updates between calls.
CHUNK_S = 1.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander walk`."""
    parser.add_argument(
        "--left",
        type=bounded_float("--left"),
        default=None,
        help="left stride length in m (default: robot.yaml default_stride_m)",
    )
    parser.add_argument(
        "--right",
        type=bounded_float("--right"),
        default=None,
        help="right stride length in m (default: robot.yaml default_stride_m)",
    )
    parser.add_argument(
        "--spine",
        type=bounded_float("--spine"),
        default=0.0,
        help="spine offset phi in rad (default 0)",
    )
    parser.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 0.0, 3600.0, lo_open=True),
        default=20.0,
        help="simulated seconds to walk (default 20)",
    )
    add_rate_arg(parser)
    add_robot_args(parser)
    add_json_arg(parser)
    parser.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer")


def run(args: argparse.Namespace) -> int:
    """Walk, measure and print."""
    from hal.robot import load_robot
    from onboard.locomotion.config import load_locomotion_config
    from wire.command import LocomotionCommand

    robot = load_robot(args.robot)
    cfg = load_locomotion_config(robot)
    lim = cfg.limits
    left = cfg.default_stride_m if args.left is None else args.left
    right = cfg.default_stride_m if args.right is None else args.right
    for flag, v in (("--left", left), ("--right", right)):
        if not lim.stride_min <= v <= lim.stride_max:
            raise UsageError(
                f"{flag} = {v:g} m is out of range; allowed "
                f"[{lim.stride_min:g}, {lim.stride_max:g}] m (robot.yaml locomotion.limits)"
            )
    if abs(args.spine) > lim.spine_max:
        raise UsageError(
            f"--spine = {args.spine:g} rad is out of range; allowed "
            f"[{-lim.spine_max:g}, {lim.spine_max:g}] rad (robot.yaml locomotion.limits)"
        )
    cmd = LocomotionCommand(left, right, args.spine)
    out = measure(
        robot, cfg, cmd, args.seconds, args.rate, args.viewer, None if args.json else Progress()
    )
    if args.json:
        print(json.dumps(out))
    else:
        c = out["command"]
        rows = [
            ("distance", out["distance_m"], "m"),
            ("lateral drift", 100.0 * out["lateral_m"], "cm"),
            ("yaw", out["yaw_rad"], "rad"),
            ("speed", out["speed_mps"], "m/s"),
            ("fell", out["fell"], ""),
            ("sway RMS", 100.0 * out["sway_rms_m"], "cm"),
            ("CoM in support", 100.0 * out["com_in_support"], "%"),
            ("CoM in contact support", 100.0 * out["com_in_contact_support"], "%"),
            ("min support margin", 100.0 * out["min_support_margin_m"], "cm"),
            ("turn radius", out["turn_radius_m"], "m"),
            ("clamped targets", out["clamped"], ""),
            ("simulated / wall time", out["rtf"], "x"),
        ]
        print(
            table(
                rows,
                f"walk: {args.seconds:g} s at {args.rate:g} Hz, left {c['left_m']:+.3f} m, "
                f"right {c['right_m']:+.3f} m, spine {c['spine_rad']:+.2f} rad",
            )
        )
    return 0


def measure(
    robot: RobotDescription,
    cfg: LocomotionConfig,
    cmd: LocomotionCommand,
    seconds: float,
    rate: float,
    viewer: bool = False,
    shown: Progress | None = None,
    tick_by_tick: bool = False,
) -> dict:
    """Walk ``seconds`` holding ``cmd`` from the home keyframe and return the JSON report.

    The walk runs in compiled calls of CHUNK_S simulated seconds (one controller plan and one
    driver call each) when they are available, else tick by tick; ``tick_by_tick`` forces the
    tick-by-tick path, the reference: both give the same walk. ``rtf`` is simulated over
    wall time of the walk and its support margins (the compiled code loaded before), ``rtf_cpu``
    over the CPU time of the walking thread: what the walk costs when a shared machine takes
    the core away part of the time.
    """
    from simulation.lockstep import LockstepRobot, WalkRecorder
    from simulation.walk_metrics import walk_metrics

    ticks = round(seconds * rate)
    chunk = max(1, round(CHUNK_S * rate))
    with LockstepRobot(robot, rate, cfg, viewer=viewer) as sim:
        sim.reset()
        rec = WalkRecorder(sim, ticks, CONTACT_EVERY)
        rec.planned = rec.planned and not tick_by_tick
        wall0, cpu0 = time.perf_counter(), time.thread_time()
        for k in range(0, ticks, chunk):
            if shown is not None and shown.due():
                el = time.perf_counter() - wall0
                shown.update(
                    f"{bar_text(k / ticks)} {100 * k / ticks:3.0f}%  sim {clock_text(sim.t)} of "
                    f"{clock_text(seconds)}  ETA {eta_text(k, ticks, el)}"
                )
            rec.walk(cmd, min(chunk, ticks - k))
        stance_margin = rec.stance_margins()
        contact_margin = rec.contact_margins()
        quat = rec.quaternions()
        wall, cpu = time.perf_counter() - wall0, time.thread_time() - cpu0
        if shown is not None:
            shown.close()
        clamped = sim.driver.counters.total
    m = walk_metrics(
        rec.t,
        rec.position[:, :2],
        quat,
        stance_margin,
        clamped,
        wall,
        1.0 / cfg.gait.frequency_hz,
    )
    return {
        "distance_m": m.distance_m,
        "lateral_m": m.lateral_m,
        "yaw_rad": m.yaw_rad,
        "speed_mps": m.speed_mps,
        "fell": m.fell,
        "sway_rms_m": m.sway_rms_m,
        "com_in_support": m.com_in_support,
        "com_in_contact_support": float(np.mean(contact_margin > 0.0)),
        "min_support_margin_m": m.min_support_margin_m,
        "turn_radius_m": m.turn_radius_m if math.isfinite(m.turn_radius_m) else None,
        "clamped": m.clamped,
        "rtf": m.rtf,
        "rtf_cpu": seconds / cpu if cpu > 0.0 else None,
        "seconds": seconds,
        "rate_hz": rate,
        "command": {"left_m": cmd.left, "right_m": cmd.right, "spine_rad": cmd.spine},
    }
