"""`salamander replay LOG.mcap`: the logged commands, at their logged times, on the simulated robot.

Feeds the ``/cmd`` records of an offboard or onboard log through the onboard's mode machine to
the locomotion controller on the MuJoCo robot (lockstep), and compares the simulated trunk path
with the logged mocap trajectory: RMS and maximum distance, drift per metre walked, and the
difference of the mean yaw rates. A first sim-to-real check: a run on the real robot that drifts
where its replay does not points at the robot, not at the planner.

Exit 0 after a replay, 2 when the log is missing, unreadable or holds no commands or mocap.
"""

from __future__ import annotations

import argparse
import json
import sys

from salamander.common import add_json_arg, add_rate_arg, add_robot_args, add_view_args, view_hooks


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander replay`."""
    parser.add_argument(
        "log", metavar="LOG.mcap", help="an offboard or onboard log (salamander ... --log DIR)"
    )
    parser.add_argument(
        "--plot",
        default=None,
        metavar="FILE.png",
        help="draw the logged and the replayed trunk paths",
    )
    parser.add_argument(
        "--onboard-config",
        default=None,
        metavar="FILE",
        help="onboard config whose modes section (watchdog timeout) the replay uses "
        "(default: onboard/onboard.yaml)",
    )
    add_robot_args(parser)
    add_rate_arg(parser)
    add_json_arg(
        parser,
        "one JSON object: rms_difference_m, max_difference_m, final_difference_m, "
        "logged_distance_m, drift_per_m, logged/sim/difference yaw rates (rad/s), duration_s, "
        "samples, commands, time_base, log (and video: file, frames, size, fps, render_s)",
    )
    add_view_args(parser)


def run(args: argparse.Namespace) -> int:
    """Replay and print the comparison."""
    from offboard.replay import ReplayError, load_run
    from wire.log_reader import LogReadError

    try:
        logged = load_run(args.log)
    except (LogReadError, ReplayError) as exc:
        print(f"salamander replay: error: {exc}", file=sys.stderr)
        return 2
    hook = view_hooks(args, logged.mocap[:, 1:3])
    from offboard.replay import plot_replay, replay
    from salamander.common import load_onboard_file
    from salamander.progress import table

    onboard = load_onboard_file(args.onboard_config).onboard
    try:
        result = replay(logged, args.robot, args.rate, onboard.modes, hook, onboard.stand.ramp_s)
    finally:
        if hook is not None:
            hook.close()  # type: ignore[attr-defined]
    out = result.metrics.as_dict()
    out["log"] = args.log
    for h in getattr(hook, "hooks", ()):
        if hasattr(h, "summary"):
            out["video"] = h.summary()
    if args.plot:
        plot_replay(result, args.plot, f"replay of {args.log}")
    if args.json:
        print(json.dumps(out))
        return 0
    m = result.metrics
    rows = [
        ("log", args.log, ""),
        ("commands replayed", m.commands, ""),
        ("duration", m.duration_s, "s"),
        ("logged distance", m.logged_distance_m, "m"),
        ("RMS difference", 100.0 * m.rms_difference_m, "cm"),
        ("max difference", 100.0 * m.max_difference_m, "cm"),
        ("drift", None if m.drift_per_m is None else 100.0 * m.drift_per_m, "cm/m"),
        ("yaw rate logged", m.logged_yaw_rate_rad_s, "rad/s"),
        ("yaw rate simulated", m.sim_yaw_rate_rad_s, "rad/s"),
        ("yaw rate difference", m.yaw_rate_difference_rad_s, "rad/s"),
        ("time base", m.time_base, ""),
    ]
    if args.plot:
        rows.append(("plot", args.plot, ""))
    if "video" in out:
        rows.append(("video", f"{out['video']['file']} ({out['video']['frames']} frames)", ""))
    print(table(rows, "replay: logged run vs the same commands in simulation"))
    return 0
