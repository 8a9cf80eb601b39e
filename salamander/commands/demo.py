"""`salamander demo`: the onboard and the offboard as two child processes over zenoh on loopback.

Starts `salamander onboard --driver mujoco` (real time) listening on the documented endpoint
tcp/127.0.0.1:7447 when it is free (else a free 127.0.0.1 port; $SALAMANDER_ENDPOINT moves the
default for the demo and the client tools), waits for its "onboard ready" line, says how to
reach the robot (monitor, estop, teleop), starts `salamander offboard --arm` connected to it
(the demo is the operator, so it arms the robot once at start), shows the offboard's progress
(a redrawn line on a terminal, plain lines otherwise), waits for the path to complete, stops both
(SIGINT, then SIGKILL after a timeout) and prints a table of the metrics of `salamander eval`
with the onboard's counters, or with --json one JSON object (cpu share of each process included).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from salamander.commands.onboard import READY_LINE
from salamander.common import (
    add_foxglove_args,
    add_json_arg,
    add_log_arg,
    add_path_controller_args,
    add_robot_args,
    add_seconds_max_arg,
    add_view_args,
    bounded_float,
)
from salamander.progress import Progress, table, tracking_rows
from simulation.processes import Child, ChildError, child_failed, cpu_seconds, cpu_share, free_port


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander demo`."""
    add_path_controller_args(parser, path="sine", controller="sac-ic")
    parser.add_argument(
        "--config",
        default=None,
        help="planner config YAML (default: offboard/planner.yaml); its sim_mocap "
        "section configures the onboard's simulated mocap stream, as in `salamander eval`",
    )
    parser.add_argument(
        "--onboard-config",
        default=None,
        help="onboard config YAML to start from (default: onboard/onboard.yaml)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the mocap noise (default 0)")
    add_seconds_max_arg(parser)
    parser.add_argument(
        "--ready-timeout",
        type=bounded_float("--ready-timeout", 0.0, 600.0, lo_open=True),
        default=60.0,
        help="seconds to wait for 'onboard ready' (default 60)",
    )
    add_robot_args(parser)
    add_log_arg(parser, "both processes record MCAP logs into DIR")
    parser.add_argument(
        "--plot", default=None, metavar="FILE.png", help="draw the target path and the trajectory"
    )
    add_foxglove_args(parser)  # the offboard child serves
    add_view_args(parser)
    add_json_arg(parser)
    parser.add_argument(
        "--robots",
        type=int,
        default=1,
        metavar="N",
        help="run N simulated robots (ids <id>-1 ... <id>-N) and their planners through one "
        "zenoh router; prints the metrics per robot (default 1: onboard and offboard directly)",
    )
    parser.add_argument(
        "--secure",
        default=None,
        metavar="DIR",
        help="every process over mutual TLS with its role's identity from DIR, through one "
        "router; a new or empty DIR gets the keys (salamander keys init). docs/security.md",
    )


def demo_endpoint() -> tuple[str, bool]:
    """The documented default endpoint when it is free, else a free port; (endpoint, default?)."""
    from salamander.common import default_endpoint

    default = default_endpoint()
    host, _, port = default.partition("/")[2].rpartition(":")
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind((host, int(port)))
        return default, True
    except OSError:
        return f"tcp/127.0.0.1:{free_port()}", False


def watch_lines(endpoint: str, is_default: bool, robot_id: str) -> list[str]:
    """How to reach the running robot from another terminal (no flags needed at the default)."""
    flags = "" if is_default else f" --zenoh-connect {endpoint}"
    return [
        f"robot {robot_id!r} listening on {endpoint}",
        f"watch: salamander monitor{flags}",
        f"stop:  salamander estop{flags}",
        f"drive: salamander teleop{flags}",
    ]


def progress_text(p: dict[str, Any]) -> str:
    """One line from an offboard ``progress`` record: path %, time, cross-track now/RMS, mode."""
    from salamander.progress import bar_text, clock_text

    def cm(v: float | None) -> str:
        return "-" if v is None else f"{100.0 * v:.1f} cm"

    frac = float(p.get("fraction") or 0.0)
    return (
        f"{bar_text(frac)} {100.0 * frac:3.0f}%  {clock_text(float(p.get('elapsed_s') or 0.0))}"
        f"  cross-track {cm(p.get('cross_track_m'))} (RMS {cm(p.get('rms_cross_track_m'))})"
        f"  mode {p.get('mode') or '-'}"
    )


def onboard_config_file(base: str | None, sim_mocap: Any, seed: int, directory: Path) -> Path:
    """An onboard config: ``base`` (default onboard.yaml) with the planner's sim_mocap and seed."""
    import dataclasses

    import yaml

    from onboard.config import DEFAULT_CONFIG
    from salamander.common import load_onboard_file
    from typedconfig import read_yaml

    data = read_yaml(base if base is not None else DEFAULT_CONFIG)
    mock = dict(data.get("sim_mocap") or {})
    mock.update(dataclasses.asdict(sim_mocap))
    mock["seed"] = seed
    data["sim_mocap"] = mock
    out = directory / "onboard.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    load_onboard_file(out)  # a bad base file fails here, naming the key, not in the child
    return out


def run_demo(args: argparse.Namespace) -> dict[str, Any]:
    """Run both processes to the end of the path; the summary dict (raises ChildError)."""
    from hal.robot import load_robot
    from offboard.controllers import UnknownControllerError, controller_class
    from offboard.paths import make_path
    from offboard.simulated_config import load_simulated_config
    from typedconfig import ConfigError

    # Bad config, path or controller: exit 2 here, before any child starts.
    film = _start_film(args)  # before MuJoCo is imported: it picks the OpenGL back end
    cfg = load_simulated_config(args.config)
    robot = load_robot(args.robot)
    hl = cfg.highlevel
    target = make_path(args.path, hl.path.spacing, hl.path)
    if film is not None:
        film = film(target.points)
    try:
        controller_class(args.controller)
    except UnknownControllerError as exc:
        raise ConfigError("--controller", "", str(exc)) from None
    if args.log:
        from wire.telemetry import LogError, check_log_dir

        try:
            check_log_dir(args.log)
        except LogError as exc:
            raise ConfigError("--log", "", str(exc)) from None
    started_wall = time.time() - 1.0
    endpoint, is_default = demo_endpoint()
    robot_id = robot.robot_id
    say = (
        (lambda _line: None)
        if args.json
        else (lambda line: print(line, file=sys.stderr, flush=True))
    )
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    children: list[Child] = []
    with tempfile.TemporaryDirectory(prefix="salamander-demo-") as tmp:
        tmpdir = Path(tmp)
        onboard_cfg = onboard_config_file(args.onboard_config, cfg.sim_mocap, args.seed, tmpdir)
        viewer: list[str] = []
        if args.viewer:  # the onboard child draws the target path on the floor
            path_csv = tmpdir / "path.csv"
            path_csv.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in target.points))
            viewer = ["--viewer", "--viewer-path", str(path_csv)]
        trajectory = tmpdir / "trajectory.csv"
        # The video is the run re-simulated from the offboard's log (`salamander replay`), so
        # filming never competes with the real-time loop for the CPU.
        log_dir = args.log or (str(tmpdir / "logs") if film is not None else None)
        log = ["--log", log_dir] if log_dir else []
        try:
            onboard = Child(
                "onboard",
                [
                    "onboard",
                    "--driver",
                    "mujoco",
                    "--config",
                    str(onboard_cfg),
                    "--robot",
                    args.robot,
                    "--robot-id",
                    robot_id,
                    "--zenoh-listen",
                    endpoint,
                    *log,
                    *viewer,
                ],
                env,
            )
            children.append(onboard)
            if not onboard.wait_for_line(READY_LINE, args.ready_timeout):
                raise child_failed(
                    onboard, f"did not print {READY_LINE!r} within {args.ready_timeout} s"
                )
            for line in watch_lines(endpoint, is_default, robot_id):
                say(line)
            off_argv = [
                "offboard",
                "--path",
                args.path,
                "--controller",
                args.controller,
                "--robot",
                args.robot,
                "--robot-id",
                robot_id,
                "--zenoh-connect",
                endpoint,
                "--json",
                "--progress",
                "0.2",
                "--arm",  # the demo is the operator: it arms the robot, once, at start
                "--trajectory",
                str(trajectory),
                *log,
            ]
            if args.config:
                off_argv += ["--config", args.config]
            if args.foxglove is not None:
                off_argv += ["--foxglove", str(args.foxglove)]
                say(
                    f"foxglove: ws://127.0.0.1:{args.foxglove} (layout: docs/foxglove/salamander.json)"
                )
            if args.seconds_max is not None:
                off_argv += ["--seconds-max", str(args.seconds_max)]
            cpu0 = {c.name: (cpu_seconds(c.pid), time.monotonic()) for c in (onboard,)}
            offboard = Child("offboard", off_argv, env)
            children.append(offboard)
            cpu0["offboard"] = (cpu_seconds(offboard.pid), time.monotonic())
            cpu1: dict[str, tuple[float | None, float]] = {}
            progress = None if args.json else Progress()
            try:
                while offboard.proc.poll() is None:
                    if onboard.proc.poll() is not None:
                        raise child_failed(onboard, "exited while the offboard was running")
                    for c in children:  # the last reading before the offboard exits
                        cpu1[c.name] = (cpu_seconds(c.pid), time.monotonic())
                    latest = offboard.last_line_starting("progress ")
                    if progress is not None and latest is not None:
                        progress.update(progress_text(json.loads(latest[len("progress ") :])))
                    time.sleep(0.2)
            finally:
                if progress is not None:
                    progress.close()
            status = offboard.proc.returncode
            lines = [ln for ln in offboard.stdout_text().splitlines() if ln.startswith("{")]
            if status not in (0, 1) or not lines:
                raise child_failed(offboard, "ended without printing its metrics")
            result = json.loads(lines[-1])
            if onboard.proc.poll() is not None:
                raise child_failed(onboard, "exited before the end of the run")
        finally:
            for c in reversed(children):
                c.stop()
        result["cpu_share"] = {
            name: cpu_share(cpu0.get(name), cpu1.get(name)) for name in ("onboard", "offboard")
        }
        if args.plot:
            _plot(cfg, args.path, trajectory, result, args.plot)
        if film is not None:
            result["video"] = _film_from_log(film, Path(log_dir), started_wall, onboard_cfg, args)  # type: ignore[arg-type]
    result.update(
        {"path": args.path, "controller": args.controller, "seed": args.seed, "endpoint": endpoint}
    )
    if args.log:
        logs = sorted(Path(args.log).glob("*.mcap"), key=lambda p: p.stat().st_mtime)
        result_logs = [str(p) for p in logs if p.stat().st_mtime >= started_wall]
        if not args.json:
            result["logs"] = result_logs
    return result


def _start_film(args: argparse.Namespace) -> Any:
    """Check --viewer/--video before anything starts; for --video a function path -> writer."""
    from salamander.common import UsageError

    if args.viewer:
        from simulation.video import RenderError, check_viewer_possible

        try:
            check_viewer_possible()
        except RenderError as exc:
            raise UsageError(str(exc)) from None
    if not args.video:
        return None
    from simulation.video import RenderError, VideoWriter, choose_gl_backend

    choose_gl_backend()

    def make(points: Any) -> VideoWriter:
        w, h = args.video_size
        try:
            return VideoWriter(args.video, points, width=w, height=h, fps=args.video_fps)
        except RenderError as exc:
            raise UsageError(str(exc)) from None

    return make


def _film_from_log(
    film: Any, log_dir: Path, since: float, onboard_cfg: Path, args: argparse.Namespace
) -> dict[str, Any]:
    """Replay the offboard log of this run in lockstep simulation through the video writer."""
    from offboard.replay import load_run, replay
    from salamander.common import load_onboard_file

    logs = [p for p in log_dir.glob("offboard-*.mcap") if p.stat().st_mtime >= since]
    try:
        if not logs:
            raise ChildError(f"no offboard log in {log_dir} to film from")
        cfg = load_onboard_file(onboard_cfg).onboard
        run = load_run(max(logs, key=lambda p: p.stat().st_mtime))
        replay(run, args.robot, cfg.loop.rate_hz, cfg.modes, film, cfg.stand.ramp_s)
    finally:
        film.close()
    return film.summary()


def _plot(cfg: Any, path_spec: str, trajectory: Path, result: dict[str, Any], out: str) -> None:
    import numpy as np

    from offboard.evaluation import EpisodeResult, plot_runs
    from offboard.metrics import TrackingMetrics
    from offboard.paths import make_path

    hl = cfg.highlevel
    path = make_path(path_spec, hl.path.spacing, hl.path)
    xy = (
        np.loadtxt(trajectory, delimiter=",", skiprows=1, ndmin=2)
        if trajectory.exists()
        else np.zeros((0, 2))
    )
    fields = TrackingMetrics.__dataclass_fields__
    metrics = TrackingMetrics(**{k: result[k] for k in fields})
    run = EpisodeResult(metrics, path, xy.reshape(-1, 2), np.zeros((0, 3)), result["wall_s"])
    plot_runs([(result.get("controller", "demo"), run)], out, f"demo on {path_spec}")


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the summary."""
    if args.robots != 1 or args.secure is not None:
        return _run_fleet(args)
    try:
        out = run_demo(args)
    except ChildError as exc:
        print(f"salamander demo: error: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(out))
    else:
        print(summary_table(out, args))
    return 0 if out.get("completed") else 1


def summary_table(out: dict[str, Any], args: argparse.Namespace) -> str:
    """The demo's result for people: tracking figures with units, counters, files written."""
    onboard = out.get("onboard") or {}
    p99 = onboard.get("period_p99_s")
    rows = [
        *tracking_rows(out),
        ("onboard mode", onboard.get("mode"), ""),
        ("onboard loop p99", None if p99 is None else 1000.0 * p99, "ms"),
        ("clamped targets", out.get("clamped"), ""),
        ("refused messages", sum((out.get("rejections") or {}).values()), ""),
        (
            "stops by cause",
            ", ".join(f"{k} {n}" for k, n in (out.get("stops_by_cause") or {}).items()) or "-",
            "",
        ),
    ]
    if args.plot:
        rows.append(("plot", args.plot, ""))
    if "video" in out:
        v = out["video"]
        rows.append(("video", f"{v['file']} ({v['frames']} frames, replayed from the log)", ""))
    for i, path in enumerate(out.get("logs") or []):
        rows.append(("log" if i == 0 else "", path, ""))
    return table(rows, f"demo: {out.get('path')} with {out.get('controller')}")


def _run_fleet(args: argparse.Namespace) -> int:
    from salamander.commands.demo_fleet import print_fleet, run_fleet
    from salamander.common import UsageError

    if not 1 <= args.robots <= 8:
        raise UsageError(
            f"--robots {args.robots}: use 1..8 (each simulated robot needs ~0.15 core)"
        )
    try:
        out = run_fleet(args)
    except ChildError as exc:
        print(f"salamander demo: error: {exc}", file=sys.stderr)
        return 1
    print_fleet(out, args.json)
    return 0 if out["completed"] else 1
