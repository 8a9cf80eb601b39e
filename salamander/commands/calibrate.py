"""`salamander calibrate joints|mocap|turning`: run a procedure, show the diff, write atomically.

Results go to the robot's calibration file (default ``calibration/robots/<robot_id>.yaml``); the
previous file is kept as ``<file>.prev``. A guard rail that refuses the result leaves the file
untouched. See docs/calibration.md for the lab procedure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from salamander.common import add_json_arg, add_robot_args, bounded_float

DEFAULT_TURNS = "0.07,0.05,0;0.08,0.03,0;0.06,0.06,0.15;0.06,0.06,0.25;0.05,0.07,0;0.06,0.06,-0.2"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander calibrate`."""
    parser.epilog = (
        "The CLI runs the procedures in simulation (--sim) against the mujoco fake driver; on the "
        "robot, follow docs/calibration.md. Exit status: 0 written (or --dry-run), 1 refused by a "
        "guard rail or not confirmed, 2 usage/config error."
    )
    sub = parser.add_subparsers(dest="procedure", metavar="PROCEDURE", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        add_robot_args(p)
        p.add_argument(
            "--sim",
            action="store_true",
            help="run against the simulated robot (mujoco fake driver, lockstep)",
        )
        p.add_argument(
            "--out",
            type=Path,
            default=None,
            help="calibration file to update (default calibration/robots/<robot_id>.yaml)",
        )
        p.add_argument("--yes", action="store_true", help="write without asking for confirmation")
        p.add_argument(
            "--dry-run", action="store_true", help="print the result and the diff, write nothing"
        )
        add_json_arg(p, "also print the result as one JSON line")

    j = sub.add_parser(
        "joints",
        help="joint zero offsets and directions (reference pose + one step per joint)",
        description="Robot on a stand; joints in the reference (home) pose held by the jig; reads "
        "the servos (offsets), then moves each joint by --step and compares the reading with the "
        "observed motion (directions).",
    )
    common(j)
    j.add_argument(
        "--inject-offsets",
        default=None,
        metavar="FILE|JSON",
        help="--sim only: miscalibration to inject, JSON or a YAML/JSON file: "
        '{"offsets": {joint: rad}, "directions": {joint: -1}}',
    )
    j.add_argument(
        "--step",
        type=bounded_float("--step", 0.02, 0.5),
        default=0.15,
        help="commanded step per joint for the direction test, rad (default 0.15)",
    )
    j.add_argument(
        "--jig-error-deg",
        type=bounded_float("--jig-error-deg", 0.0, 5.0),
        default=0.0,
        help="--sim only: RMS placement error of the simulated jig, deg (default 0)",
    )

    m = sub.add_parser(
        "mocap",
        help="mocap rigid-body to trunk offset (reference marker + straight walk)",
        description="A loose marker held on the trunk reference point while the robot stands gives "
        "the translation; a straight walk with equal strides gives the yaw.",
    )
    common(m)
    m.add_argument(
        "--body-offset",
        default="0.03,-0.02,0.015,5",
        metavar="X,Y,Z,YAW_DEG",
        help="--sim only: pose of the simulated rigid body on the trunk "
        "(m, m, m, deg; default 0.03,-0.02,0.015,5)",
    )
    m.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 5.0, 600.0),
        default=15.0,
        help="length of the straight walk, simulated s (default 15)",
    )
    m.add_argument(
        "--noise-mm",
        type=bounded_float("--noise-mm", 0.0, 10.0),
        default=0.5,
        help="--sim only: mocap position noise, mm RMS (default 0.5)",
    )

    t = sub.add_parser(
        "turning",
        help="stride difference / spine offset vs turning radius table and model",
        description="Walks a circle for each command, fits its radius after the transient and fits "
        "curvature = c0 + c1*(left-right) + c2*spine (eq. 13's phi0 for a radius).",
    )
    common(t)
    t.add_argument(
        "--commands",
        default=DEFAULT_TURNS,
        metavar="L,R,PHI;...",
        help=f"commands to walk: left m, right m, spine rad; ';' between commands "
        f"(default {DEFAULT_TURNS})",
    )
    t.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 10.0, 600.0),
        default=25.0,
        help="simulated seconds per command (default 25)",
    )
    t.add_argument(
        "--transient",
        type=bounded_float("--transient", 0.0, 60.0),
        default=5.0,
        help="seconds ignored at the start of each walk (default 5)",
    )


def _parse_injection(text: str | None) -> tuple[dict[str, float], dict[str, int]]:
    from typedconfig import ConfigError, read_yaml

    if not text:
        return {}, {}
    path = Path(text)
    if path.is_file():
        data, source = read_yaml(path), str(path)
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(
                "--inject-offsets", "", f"neither a file nor valid JSON: {exc}"
            ) from None
        source = "--inject-offsets"
    if not isinstance(data, dict) or set(data) - {"offsets", "directions"}:
        raise ConfigError(
            source, "", 'expected {"offsets": {joint: rad}, "directions": {joint: +-1}}'
        )
    return dict(data.get("offsets") or {}), dict(data.get("directions") or {})


def _parse_turns(text: str) -> list[tuple[float, float, float]]:
    out = []
    for part in text.split(";"):
        if not part.strip():
            continue
        try:
            left, right, spine = (float(v) for v in part.split(","))
        except ValueError:
            raise SystemExit(
                f"salamander calibrate turning: error: --commands entry {part!r} is not L,R,PHI"
            ) from None
        out.append((left, right, spine))
    return out


def _confirm(args: argparse.Namespace) -> bool:
    if args.yes:
        return True
    if not sys.stdin.isatty():
        print("not written: pass --yes to write without a terminal to confirm on", file=sys.stderr)
        return False
    return input("write this calibration? [y/N] ").strip().lower() in ("y", "yes")


def run(args: argparse.Namespace) -> int:
    """Run the chosen procedure, print result and diff, write the file atomically."""
    from calibration.errors import CalibrationRefusedError
    from calibration.store import diff as text_diff
    from calibration.store import now_iso, read_existing, render, with_section, write_calibration
    from hal.calibration import default_path
    from hal.robot import load_robot

    robot = load_robot(args.robot)
    if not args.sim:
        print(
            f"salamander calibrate {args.procedure}: error: only --sim runs from the CLI so far; "
            "on the robot follow docs/calibration.md (the procedures take your driver, jig, "
            "observer and mocap source as arguments)",
            file=sys.stderr,
        )
        return 2
    out = args.out or default_path(robot.robot_id)
    existing = read_existing(out, robot.joint_names)
    try:
        section, summary = _RUNNERS[args.procedure](args, robot, now_iso())
    except CalibrationRefusedError as exc:
        print(f"salamander calibrate {args.procedure}: refused: {exc}", file=sys.stderr)
        print(f"{out} was not changed", file=sys.stderr)
        return 1
    from salamander.progress import table

    print(table([(k, v, "") for k, v in summary.items()], f"calibrate {args.procedure} (sim)"))
    if args.json:
        print(json.dumps(summary))
    new = with_section(existing, robot.robot_id, args.procedure, section)
    old_text = out.read_text() if out.exists() else ""
    change = text_diff(old_text, render(new), out)
    print(change or f"no change to {out}")
    if args.dry_run:
        print("dry run: nothing written")
        return 0
    if not _confirm(args):
        return 1
    result = write_calibration(out, new, robot.joint_names)
    print(
        f"wrote {result.path}" + (f" (previous kept as {result.backup})" if result.backup else "")
    )
    return 0


def _run_joints(args: argparse.Namespace, robot: Any, date: str) -> tuple[Any, dict[str, Any]]:
    from calibration.procedures.joint_offsets import estimate_joints, joints_section
    from simulation.lab_fixtures import run_joints_sim

    offsets, directions = _parse_injection(args.inject_offsets)
    m = run_joints_sim(robot, offsets, directions, math.radians(args.jig_error_deg), args.step)
    result = estimate_joints(m)
    summary: dict[str, Any] = {
        name: f"offset {math.degrees(c.offset_rad):+7.3f} deg  direction {c.direction:+d}"
        for name, c in result.joints.items()
    }
    if offsets or directions:
        worst = max(abs(result.joints[n].offset_rad - offsets.get(n, 0.0)) for n in result.joints)
        wrong = [n for n, c in result.joints.items() if c.direction != directions.get(n, 1)]
        summary["worst offset error (deg)"] = round(math.degrees(worst), 4)
        summary["wrong directions"] = ", ".join(wrong) or "none"
    return joints_section(
        result, "joints: jig reference pose + step per joint (sim)", date
    ), summary


def _run_mocap(args: argparse.Namespace, robot: Any, date: str) -> tuple[Any, dict[str, Any]]:
    from calibration.procedures.mocap_offset import estimate_mocap_offset, mocap_section
    from simulation.lab_fixtures import run_mocap_sim

    try:
        x, y, z, yaw_deg = (float(v) for v in args.body_offset.split(","))
    except ValueError:
        raise SystemExit(
            f"salamander calibrate mocap: error: --body-offset {args.body_offset!r} is not X,Y,Z,YAW_DEG"
        ) from None
    data, mocap = run_mocap_sim(
        robot, (x, y, z), math.radians(yaw_deg), args.seconds, args.noise_mm / 1000.0
    )
    res = estimate_mocap_offset(**data)
    u, yaw = mocap.expected_offset()
    summary = {
        "translation (m)": [round(float(v), 5) for v in res.translation],
        "yaw (deg)": round(math.degrees(res.yaw_rad), 3),
        "yaw spread per cycle (deg)": round(math.degrees(res.yaw_spread_rad), 3),
        "walk distance (m)": round(res.walk_distance_m, 3),
        "translation error (mm)": round(float(max(abs(res.translation - u))) * 1000.0, 3),
        "yaw error (deg)": round(abs(math.degrees(res.yaw_rad - yaw)), 4),
    }
    return mocap_section(res, "mocap: reference marker + straight walk (sim)", date), summary


def _run_turning(args: argparse.Namespace, robot: Any, date: str) -> tuple[Any, dict[str, Any]]:
    from calibration.procedures.turning import fit_turning_model, turning_section
    from salamander.progress import Progress, SimClockProgress
    from simulation.lab_fixtures import run_turning_sim

    commands = _parse_turns(args.commands)
    shown = SimClockProgress(len(commands) * args.seconds, Progress(), "turning circles")
    try:
        rows = run_turning_sim(robot, commands, args.seconds, args.transient, shown)
    finally:
        shown.close()
    summary: dict[str, Any] = {
        f"({r.left_m:g}, {r.right_m:g}, {r.spine_rad:g})": f"radius {r.radius_m:9.3f} m  "
        f"curvature {r.curvature_per_m:+.4f}/m  speed {r.speed_mps:.3f} m/s"
        for r in rows
    }
    model = fit_turning_model(rows)
    summary["model"] = (
        f"curvature = {model.curvature0:+.4f} {model.per_stride_difference:+.3f}"
        f"*(left-right) {model.per_spine:+.4f}*spine  (1/m)"
    )
    summary["worst radius error"] = f"{model.max_relative_error:.1%}"
    section = turning_section(rows, model, "turning: circles per command, circle fit (sim)", date)
    return section, summary


_RUNNERS = {"joints": _run_joints, "mocap": _run_mocap, "turning": _run_turning}
