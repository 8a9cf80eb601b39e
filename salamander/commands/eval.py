"""`salamander eval`: closed-loop path following in lockstep simulation, with metrics and a plot.

The loop runs the offboard service's high-level step (fusion, tracker, supervisor, controller), so
``--json`` reports the demo's ``fusion``, ``stops_by_cause`` and ``supervisor`` figures too.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from salamander.common import (
    UsageError,
    add_json_arg,
    add_path_controller_args,
    add_robot_args,
    add_seconds_max_arg,
    add_view_args,
    bounded_float,
    view_hooks,
)
from salamander.progress import table, tracking_rows


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander eval`."""
    from offboard.controllers.integral_ablation import MAX_SCALE

    add_path_controller_args(parser)
    parser.add_argument(
        "--config",
        default=None,
        help="planner config YAML (default: offboard/planner.yaml); its offboard: section's "
        "fusion, supervisor and recovery apply, as in `salamander offboard`",
    )
    add_seconds_max_arg(parser, "simulated seconds")
    parser.add_argument("--seed", type=int, default=0, help="seed of the mocap noise (default 0)")
    parser.add_argument(
        "--start-offset",
        type=bounded_float("--start-offset", -2.0, 2.0),
        default=0.0,
        help="start this far left of the path start, m (default 0)",
    )
    parser.add_argument(
        "--start-yaw",
        type=bounded_float("--start-yaw", -3.2, 3.2),
        default=0.0,
        help="start heading relative to the path, rad (default 0)",
    )
    parser.add_argument(
        "--mocap-noise",
        type=bounded_float("--mocap-noise", 0.0, 0.1),
        default=None,
        help="mocap position noise std, m (default: config)",
    )
    parser.add_argument(
        "--mocap-latency",
        type=bounded_float("--mocap-latency", 0.0, 0.5),
        default=None,
        help="mocap latency, s (default: config)",
    )
    parser.add_argument(
        "--integral-scale",
        type=bounded_float("--integral-scale", 0.0, MAX_SCALE),
        default=None,
        metavar="K",
        help="multiply a SAC-IC policy's integral input by K (0 removes it): what the trained "
        "network does with its integral term (default: unchanged)",
    )
    parser.add_argument(
        "--gait-floor",
        action="store_true",
        help="also replay the run's own gait open loop (its mean command per gait phase) and "
        "report that gait's sway floor and the run's RMS over it, the straight-path bar of "
        "docs/results.md (--json keys gait_floor_rms_m, gait_floor_speed_mps, "
        "gait_floor_heading_drift_rad, speed_mps, floor_ratio)",
    )
    add_robot_args(parser)
    add_json_arg(parser)
    parser.add_argument(
        "--plot", default=None, metavar="FILE.png", help="draw target path and trajectory"
    )
    add_view_args(parser)


def run(args: argparse.Namespace) -> int:
    """Run one episode and print the metrics."""
    from dataclasses import replace

    from hal.robot import load_robot
    from offboard.paths import make_path
    from offboard.simulated_config import load_simulated_config

    cfg = load_simulated_config(args.config, load_robot(args.robot).robot_id)
    hl = cfg.highlevel
    path = make_path(args.path, hl.path.spacing, hl.path)
    hook = view_hooks(args, path.points)
    if not args.json:
        from salamander.progress import Progress, SimPathProgress
        from simulation.video import Hooks

        shown = SimPathProgress(path, Progress(), f"{args.controller} on {args.path}")
        hook = Hooks([*getattr(hook, "hooks", ()), shown])
    from offboard.controllers.integral_ablation import NoIntegralError
    from offboard.evaluation import evaluate, plot_runs  # after the OpenGL back end is chosen

    mocap = cfg.sim_mocap
    if args.mocap_noise is not None:
        mocap = replace(mocap, noise_m=args.mocap_noise)
    if args.mocap_latency is not None:
        mocap = replace(mocap, latency_s=args.mocap_latency)
    cfg = replace(cfg, sim_mocap=mocap)
    try:
        result = evaluate(
            args.path,
            args.controller,
            cfg,
            args.seed,
            args.seconds_max,
            args.start_offset,
            args.start_yaw,
            args.robot,
            None if hook is None else {"step_hook": hook},
            args.integral_scale,
        )
    except NoIntegralError:
        raise UsageError(
            f"--integral-scale: controller {args.controller!r} reads no integral term; give a "
            "policy with integral compensation (e.g. sac-ic)"
        ) from None
    finally:
        if hook is not None:
            hook.close()  # type: ignore[attr-defined]
    out = result.summary()
    out.update({"path": args.path, "controller": args.controller, "seed": args.seed})
    if args.integral_scale is not None:
        out["integral_scale"] = args.integral_scale
    if args.gait_floor:
        try:
            out.update(_gait_floor(result, cfg.loop.control_period_s, args.robot))
        except ValueError as exc:
            raise UsageError(
                f"--gait-floor: the run's gait cannot be replayed: {exc} (the run lasted "
                f"{result.metrics.duration_s:.1f} s)"
            ) from None
    for h in getattr(hook, "hooks", ()):
        if hasattr(h, "summary"):
            out["video"] = h.summary()
    if args.plot:
        plot_runs([(args.controller, result)], args.plot, f"{args.controller} on {args.path}")
    if args.json:
        print(json.dumps(out))
    else:
        stops = ", ".join(f"{k} {n}" for k, n in out["stops_by_cause"].items()) or "-"
        rows = [*tracking_rows(out), ("clamped targets", out.get("clamped"), "")]
        rows.append(("stops by cause", stops, ""))
        rows.append(("simulated / wall time", out.get("sim_per_wall"), "x"))
        if args.gait_floor:
            rows.append(("own gait's sway floor", out["gait_floor_rms_m"], "m"))
            rows.append(("RMS / floor", out["floor_ratio"], ""))
        if args.plot:
            rows.append(("plot", args.plot, ""))
        if "video" in out:
            v = out["video"]
            rows.append(
                ("video", f"{v['file']} ({v['frames']} frames, {v['size'][0]}x{v['size'][1]})", "")
            )
            rows.append(("rendering", v["render_s"], "s"))
        print(table(rows, f"eval: {args.path} with {args.controller} (seed {args.seed})"))
    return 0 if result.metrics.completed else 1


def _gait_floor(result: Any, control_period_s: float, robot: str) -> dict[str, float]:
    """The run's own gait's sway floor (offboard/fair_runs.py) and the run's RMS over it."""
    from offboard.fair_runs import gait_floor, run_speed

    floor = gait_floor(result, control_period_s, robot=robot)
    rms = result.metrics.rms_cross_track_m
    return {
        "gait_floor_rms_m": floor.rms_m,
        "gait_floor_speed_mps": floor.speed_mps,
        # A replay that turns is not a straight walk: its distance from one line grows with the
        # turn, and the floor with it.
        "gait_floor_heading_drift_rad": floor.heading_drift_rad,
        "speed_mps": run_speed(result, robot),
        "floor_ratio": rms / floor.rms_m if floor.rms_m > 0.0 else float("inf"),
    }
