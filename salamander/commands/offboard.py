"""`salamander offboard`: the planner process (mocap -> fusion -> tracker -> controller -> zenoh).

Exit status: 0 when the path was completed, 1 when the run ended otherwise (corridor, timeout,
no onboard, interrupted), 2 on a bad config or bad flags.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import threading
from typing import Any

from salamander.common import (
    add_foxglove_args,
    add_json_arg,
    add_log_arg,
    add_path_controller_args,
    add_robot_args,
    add_robot_id_arg,
    add_seconds_max_arg,
    add_zenoh_args,
    bounded_float,
    link_config_from_args,
    start_foxglove,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander offboard`."""
    add_path_controller_args(parser)
    parser.add_argument(
        "--config",
        default=None,
        help="offboard config YAML (default: offboard/planner.yaml; keys: docs/configuration.md)",
    )
    parser.add_argument(
        "--calibration",
        default=None,
        metavar="FILE",
        help="the robot's calibration file, whose mocap section is the rigid body's trunk offset "
        "(overrides the config's calibration key; default: calibration/robots/<robot_id>.yaml "
        "when it exists; not used by the simulator's stream)",
    )
    add_robot_id_arg(parser)
    add_robot_args(parser)
    add_zenoh_args(parser, role="planner")
    add_log_arg(
        parser,
        "record poses, observations, commands, state and mode changes "
        "to DIR/offboard-<time>-<pid>.mcap",
    )
    add_foxglove_args(parser)
    add_seconds_max_arg(parser)
    parser.add_argument(
        "--arm",
        action="store_true",
        help="arm the robot once at start (the operator's act, like `salamander arm`); never "
        "again after an e-stop: the planner then waits for an operator's arm. Plaintext links "
        "only: on a secure link only an operator identity may arm",
    )
    add_json_arg(parser, "print the metrics as one JSON object on stdout")
    parser.add_argument(
        "--progress",
        type=bounded_float("--progress", 0.05, 3600.0),
        default=None,
        metavar="S",
        help="every S seconds print a line 'progress {json}' on stdout: fraction (of the path), "
        "elapsed_s, cross_track_m, rms_cross_track_m (so far), mode (onboard), reason (supervisor)",
    )
    parser.add_argument(
        "--trajectory",
        default=None,
        metavar="FILE.csv",
        help="write the trunk positions the metrics used (x,y per mocap sample)",
    )


def _progress_thread(service: Any, every_s: float) -> threading.Event:
    """Print ``progress {json}`` every ``every_s`` until the returned event is set."""
    done = threading.Event()

    def tick() -> None:
        while not done.wait(every_s):
            print("progress " + json.dumps(service.progress()), flush=True)

    threading.Thread(target=tick, name="progress", daemon=True).start()
    return done


def run(args: argparse.Namespace) -> int:
    """Build the service from config and flags, run it, print the metrics."""
    from hal.robot import load_robot
    from offboard.config import DEFAULT_CONFIG, with_calibration
    from offboard.controllers import UnknownControllerError, controller_from_config
    from offboard.paths import make_path
    from offboard.service import OffboardService, log_path
    from offboard.simulated_config import load_simulated_config
    from onboard.locomotion.config import load_locomotion_config
    from typedconfig import ConfigError
    from wire.link import Link
    from wire.protocol.keys import validate_name

    # The calibration (mocap offset, turning) is the robot's: applied once the file is known.
    cfg = load_simulated_config(args.config, robot_id=None)
    if args.calibration is not None:
        cfg = dataclasses.replace(cfg, calibration=args.calibration)
    robot = load_robot(args.robot)
    cfg = with_calibration(cfg, robot.robot_id, args.config or str(DEFAULT_CONFIG))
    robot_id = args.robot_id or robot.robot_id
    try:
        validate_name(robot_id)
    except ValueError as exc:
        raise ConfigError("--robot-id", "", str(exc)) from None
    limits = load_locomotion_config(robot).limits
    hl = cfg.highlevel
    path = make_path(args.path, hl.path.spacing, hl.path)
    try:
        controller = controller_from_config(args.controller, cfg, limits)
    except UnknownControllerError as exc:
        raise ConfigError("--controller", "", str(exc)) from None
    link_cfg = link_config_from_args(args, cfg.offboard.link)
    identity = link_cfg.security.identity
    if args.arm and identity is not None and not _is_operator(identity):
        raise ConfigError(
            "--arm",
            "",
            f"on a secure link only an operator may arm, not {identity}: drop --arm and run "
            "`salamander arm --secure DIR` (the operator's identity)",
        )

    recorder = None
    live = start_foxglove(args, f"salamander offboard {robot_id}")
    if args.log or live is not None:
        from onboard.foxglove_view import make_view
        from wire.telemetry import LogError, Recorder, check_log_dir

        try:
            if args.log:
                check_log_dir(args.log)
            recorder = Recorder(
                log_path(args.log, "offboard") if args.log else None,
                view=make_view(robot, required=live is not None),
                live=live,
            )
        except LogError as exc:
            if live is not None:
                live.close()
            raise ConfigError("--log", "", str(exc)) from None
        recorder.write("/path", {"name": path.name, "points": path.points})
    link = Link(link_cfg)
    try:
        service = OffboardService(
            cfg,
            link,
            path,
            controller,
            robot_id=robot_id,
            recorder=recorder,
            seconds_max=args.seconds_max,
            arm=args.arm,
        )

        def on_signal(_signum: int, _frame: object) -> None:
            service.request_stop()

        previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        ticker = _progress_thread(service, args.progress) if args.progress else None
        try:
            result = service.run()
        finally:
            if ticker is not None:
                ticker.set()
            for s, handler in previous.items():
                signal.signal(s, handler)
    finally:
        link.close()
        if recorder is not None:
            recorder.close()
    if args.trajectory:
        import numpy as np

        np.savetxt(
            args.trajectory,
            result.xy.reshape(-1, 2),
            delimiter=",",
            header="x,y",
            comments="",
            fmt="%.6f",
        )
    out = result.summary()
    out.update({"path": args.path, "controller": args.controller, "robot_id": robot_id})
    if recorder is not None and recorder.path is not None:
        st = recorder.status()
        out["log"] = str(recorder.path)
        out["log_status"] = {
            "state": st.state.name,
            "records": st.records,
            "dropped": st.dropped,
            "faults": st.faults,
            "error": st.error,
        }
    if args.json:
        print(json.dumps(out), flush=True)
    else:
        for k, v in out.items():
            print(f"{k:22s} {v}")
        sys.stdout.flush()
    return 0 if result.metrics.completed else 1


def _is_operator(identity: str) -> bool:
    from typedconfig import ConfigError
    from wire.security import SecurityError, is_operator

    try:
        return is_operator(identity)
    except SecurityError as exc:
        raise ConfigError("--identity", "", str(exc)) from None
