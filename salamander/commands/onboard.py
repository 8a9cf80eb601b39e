"""`salamander onboard`: run the onboard service (locomotion + HAL) until SIGINT/SIGTERM.

Prints ``onboard ready`` (stdout and stderr) once the driver is enabled and the zenoh session
is up, and ``onboard stopped: torque off, ...`` (stderr) after a clean stop (SIGINT, SIGTERM,
``--seconds``). The robot starts standing and disarmed: it walks only after an operator arms it
(`salamander arm`, ``g`` in `salamander teleop`, or `salamander offboard --arm`). Exit codes: 0
normal stop, 2 bad config or flags, 3 driver fault at start-up.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
from types import FrameType

from salamander.common import (
    UsageError,
    add_driver_args,
    add_foxglove_args,
    add_insecure_arg,
    add_log_arg,
    add_robot_id_arg,
    add_zenoh_args,
    bounded_float,
    check_exposure,
    link_config_from_args,
    load_onboard_file,
    start_foxglove,
)

EXIT_OK = 0
EXIT_CONFIG = 2
EXIT_DRIVER_FAULT = 3
READY_LINE = "onboard ready"
STOPPED_LINE = "onboard stopped"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander onboard`."""
    parser.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="onboard config YAML (default: the shipped onboard/onboard.yaml)",
    )
    add_driver_args(parser, default=None)
    parser.add_argument(
        "--robot",
        default=None,
        help="robot description name or path to robot.yaml (default: the config's)",
    )
    add_robot_id_arg(parser)
    add_zenoh_args(parser, role="robot")
    add_insecure_arg(parser, "said in the log and in State's faults")
    add_log_arg(parser, "write an MCAP log to DIR (overrides config)")
    add_foxglove_args(parser)
    parser.add_argument(
        "--viewer",
        action="store_true",
        help="mujoco driver: open MuJoCo's viewer on the robot (needs a display: exit 2 "
        "without one)",
    )
    parser.add_argument(
        "--viewer-path",
        default=None,
        metavar="FILE.csv",
        help="with --viewer: draw this path (CSV with header x,y) and the trunk's trajectory on "
        "the floor",
    )
    parser.add_argument(
        "--calibration",
        default=None,
        metavar="FILE",
        help="joint calibration for a bus driver (overrides the config's calibration key; "
        "default: calibration/robots/<robot_id>.yaml when it exists; not used by the simulated "
        "robot)",
    )
    parser.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 0.0, 1e7, lo_open=True),
        default=None,
        help="stop after this many seconds of loop time (default: run until SIGINT/SIGTERM)",
    )


def _error(text: str) -> int:
    print(f"salamander onboard: error: {text}", file=sys.stderr)
    return EXIT_CONFIG


def _security_text(session: object) -> str:
    identity = getattr(session, "identity", None)
    return "plaintext" if identity is None else f"mutual TLS as {identity}"


def _with_viewer(cfg, path_csv: str | None):
    """The mujoco driver with MuJoCo's viewer as its step hook (path and trajectory drawn)."""
    from simulation.video import RenderError, Viewer, choose_gl_backend, load_path_csv
    from typedconfig import ConfigError

    if cfg.driver.name != "mujoco":
        raise ConfigError(
            "--viewer", "", f"the viewer shows the simulated robot; the driver is {cfg.driver.name}"
        )
    choose_gl_backend()
    try:
        hook = Viewer(load_path_csv(path_csv) if path_csv else None, pace=False)
    except RenderError as exc:
        raise ConfigError("--viewer", "", str(exc)) from None
    kwargs = {**cfg.driver.kwargs, "step_hook": hook}
    return dataclasses.replace(cfg, driver=dataclasses.replace(cfg.driver, kwargs=kwargs))


def _simulation_extras(cfg, driver, sim_mocap) -> dict:
    """The simulated robot's clock and mocap stream, attached beside the service (mujoco only)."""
    if cfg.driver.name != "mujoco":
        return {}
    from simulation.onboard_extras import simulated_robot_extras

    return simulated_robot_extras(driver, sim_mocap)


def run(args: argparse.Namespace) -> int:
    """Load the config, build the driver and the link, run the loop."""
    from hal.errors import HalError
    from hal.robot import load_robot
    from onboard.config import DriverConfig, OnboardLinkConfig, check_config
    from onboard.service import OnboardService, build_driver
    from typedconfig import ConfigError
    from wire.link import Link, LinkError
    from wire.telemetry import LogError, check_log_dir

    try:
        config_file = load_onboard_file(args.config)
        cfg = config_file.onboard
        source = args.config or "onboard.yaml"
        changes: dict[str, object] = {}
        if args.robot is not None:
            changes["robot"] = args.robot
        if args.robot_id is not None:
            changes["robot_id"] = args.robot_id
        if args.driver is not None and args.driver != cfg.driver.name:
            # The config's kwargs belong to its driver; another driver starts from its defaults.
            changes["driver"] = DriverConfig(name=args.driver)
        if args.calibration is not None:
            changes["calibration"] = args.calibration
        if args.log is not None:
            changes["telemetry"] = dataclasses.replace(cfg.telemetry, log_dir=args.log)
        link = link_config_from_args(args, cfg.link, robot_id=args.robot_id or cfg.robot_id)
        check_exposure(link)
        changes["link"] = OnboardLinkConfig(
            **{f.name: getattr(link, f.name) for f in dataclasses.fields(link)}
        )
        cfg = check_config(dataclasses.replace(cfg, **changes), f"{source} with flags")
        if cfg.telemetry.log_dir is not None:
            check_log_dir(cfg.telemetry.log_dir)
        robot = load_robot(cfg.robot)
        if args.viewer:
            cfg = _with_viewer(cfg, args.viewer_path)
        driver, clock = build_driver(cfg, robot, args.clock_mode)
        extras = _simulation_extras(cfg, driver, config_file.sim_mocap)
    except ConfigError as exc:
        return _error(str(exc))
    except HalError as exc:  # an unknown robot, an unknown driver
        return _error(str(exc))
    except LogError as exc:
        return _error(f"--log: {exc}")

    try:
        live = start_foxglove(args, f"salamander onboard {robot.robot_id}")
    except UsageError as exc:
        driver.close()
        return _error(str(exc))
    try:
        session = Link(cfg.link)
    except (ConfigError, LinkError) as exc:
        driver.close()
        if live is not None:
            live.close()
        return _error(str(exc))
    try:
        service = OnboardService(cfg, driver, robot, clock, session, live=live, **extras)
    except LogError as exc:
        session.close()
        driver.close()
        return _error(f"--log: {exc}")
    try:
        service.start()
    except HalError as exc:
        print(f"salamander onboard: driver fault at start-up: {exc}", file=sys.stderr)
        service.close()
        return EXIT_DRIVER_FAULT

    def on_signal(_signum: int, _frame: FrameType | None) -> None:
        service.stop()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(READY_LINE, flush=True)
        print(
            f"{READY_LINE}: robot {service.robot_id}, driver {driver.name}, "
            f"listen {session.listen}, connect {session.connect}, {_security_text(session)}, "
            f"{cfg.loop.rate_hz:g} Hz; disarmed until an operator arms it (salamander arm)",
            file=sys.stderr,
            flush=True,
        )
        service.run(until=args.seconds)
    finally:
        service.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
        hook = cfg.driver.kwargs.get("step_hook")
        if hook is not None and hasattr(hook, "close"):
            hook.close()
    # close() turns torque off before it disconnects; say so for whoever supervises the process.
    print(f"{STOPPED_LINE}: torque off, {driver.name} driver {driver.state.value}", file=sys.stderr)
    for name, b in driver.bus_stats().items():
        latency = (
            "-"
            if b.latency_p50_s is None
            else f"{b.latency_p50_s * 1e3:.2f}/{(b.latency_p99_s or 0.0) * 1e3:.2f} ms"
        )
        print(
            f"bus {name}: tx {b.tx}, rx {b.rx}, reply p50/p99 {latency}, timeouts {b.timeouts}, "
            f"stray {b.stray}, error frames {b.error_frames} (bus-off {b.bus_off}, "
            f"error-passive {b.error_passive}), last error: {b.last_error or 'none'}",
            file=sys.stderr,
        )
    return EXIT_OK
