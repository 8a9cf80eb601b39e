"""`salamander doctor`: check what a first robot bring-up needs, and say how to fix each problem.

Checks, in bring-up order: the robot description (robot.yaml + MJCF), the bus configuration and
the calibration file (including that the calibrated limits fit the servos' ranges), the CAN links
(up, not bus-off, at the configured bitrate, via ``ip -details link show``; socketcan only) or
the serial adapter (device permissions, USB latency timer), the zenoh endpoints of the onboard
config (listen endpoints free on this host, connect endpoints reachable), and this host's clock
offset to the robot's (a heartbeat exchange with the onboard, docs/protocol.md "Clocks"). ``--driver`` defaults to the onboard config's.
Each line: status (ok, warn, fail, n/a), what was seen, and ``fix:`` when something is wrong.
``--json`` prints a list of {name, status, detail, fix}. Exit 0 when no check fails, 1 otherwise,
2 for bad flags.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import json
import socket
from typing import Any

from hal.bringup import FAIL, NA, OK, WARN, Check
from salamander.common import (
    add_bus_args,
    add_json_arg,
    add_robot_id_arg,
    add_zenoh_args,
    bounded_float,
    link_config_from_args,
)

EXIT_FAILED = 1
CLOCK_WARN_S = 1.0  # beyond this offset doctor suggests NTP (the stack copes, but clocks step)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander doctor`."""
    parser.epilog = (
        "Checks: onboard config, robot description (robot.yaml + MJCF), calibration file, bus "
        "config and that the calibrated limits fit the servos, CAN links (ip -details link show: "
        "up, not bus-off, bitrate) or serial device permissions and USB latency timer, every "
        "servo answering, zenoh listen endpoints free and connect endpoints reachable, and this "
        "host's clock offset to the robot's (a heartbeat exchange with the onboard). Each line: ok, warn, "
        "fail or n/a, what was seen and a fix. Exit status: 0 nothing failed, 1 a check failed, "
        "2 bad flags."
    )
    parser.add_argument(
        "--config", default=None, metavar="FILE", help="onboard config YAML (default: shipped)"
    )
    add_bus_args(parser, required=False)
    add_robot_id_arg(parser)
    add_zenoh_args(parser, role="operator")
    parser.add_argument(
        "--timeout",
        type=bounded_float("--timeout", 0.0, 60.0),
        default=2.0,
        help="seconds to wait for a peer's answer (endpoint connect, State), default 2",
    )
    add_json_arg(parser, "print the checks as JSON")


def _guarded(name: str, fn: Any) -> tuple[Check, Any]:
    from hal.errors import HalError
    from typedconfig import ConfigError

    try:
        return Check(name, OK, "valid"), fn()
    except (HalError, ConfigError) as exc:
        return Check(name, FAIL, str(exc), "fix the file and key named above"), None


def check_endpoint(endpoint: str, listen: bool, timeout: float) -> Check:
    """A listen endpoint can be bound on this host; a connect endpoint accepts a connection."""
    proto, _, rest = endpoint.partition("/")
    host, _, port_text = rest.rpartition(":")
    host = host.strip("[]")
    name = f"zenoh {'listen' if listen else 'connect'} {endpoint}"
    if proto not in ("tcp", "tls") or not port_text.isdigit():
        return Check(name, NA, f"only tcp/tls endpoints are checked, not {proto}")
    port = int(port_text)
    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
    except socket.gaierror as exc:
        return Check(
            name, FAIL, f"cannot resolve {host!r}: {exc}", "fix the host name or use an IP"
        )
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        if listen:
            try:
                sock.bind((host, port))
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    return Check(
                        name,
                        WARN,
                        f"port {port} already in use on {host}",
                        "an onboard may already run (salamander monitor); else pick a free port",
                    )
                return Check(
                    name,
                    FAIL,
                    f"cannot listen on {host}:{port}: {exc.strerror}",
                    "use an address of this host (ip -brief addr) in link.listen",
                )
            return Check(name, OK, f"{host}:{port} free to listen on")
        sock.settimeout(timeout)
        try:
            sock.connect((host, port))
        except OSError as exc:
            return Check(
                name,
                FAIL,
                f"nothing answers at {host}:{port}: {exc.strerror or exc}",
                "start the peer (salamander onboard / offboard) or fix link.connect; check the "
                "network and firewall",
            )
        return Check(name, OK, f"{host}:{port} accepts connections")


def check_servos(driver: Any) -> Check:
    """Every joint's servo answers on the bus, and no unknown id does (a scan, torque off)."""
    from hal.errors import HalError
    from salamander.commands.scan import DEFAULT_CAN_IDS, parse_ids, summarize

    name = "servos on the bus"
    try:
        if driver.name == "can":
            found = driver.scan(
                tuple(dict.fromkeys((*driver.robot.servo_ids, *parse_ids(DEFAULT_CAN_IDS))))
            )
        else:
            found = driver.scan()
    except HalError as exc:
        return Check(name, FAIL, str(exc), "fix the bus first (see the checks above)")
    result = summarize(driver.robot, found)
    if result["missing"]:
        return Check(
            name,
            FAIL,
            f"no answer for {', '.join(result['missing'])}",
            "check power, wiring, id (= servo_id in robot.yaml) and baud rate/bitrate of "
            "those servos; salamander scan lists what answers",
        )
    if result["unexpected"]:
        return Check(
            name,
            WARN,
            f"ids not in robot.yaml answer: {', '.join(map(str, result['unexpected']))}",
            "set their id to a joint's servo_id, or remove them from the bus",
        )
    return Check(name, OK, f"all {len(found)} servos answer")


def check_clock_offset(link_cfg: Any, robot_id: str, timeout: float) -> Check:
    """This host's clock against the robot's, from a heartbeat exchange with the onboard."""
    from typedconfig import ConfigError
    from wire.clock_exchange import ClockExchange
    from wire.link import Link, LinkError

    name = "clock offset to the robot"
    try:
        link = Link(link_cfg)
    except (ConfigError, LinkError) as exc:
        return Check(name, FAIL, f"cannot open a zenoh session: {exc}", "fix the zenoh flags")
    try:
        est = ClockExchange(link, robot_id).sync(timeout)
    finally:
        link.close()
    if est is None:
        return Check(
            name,
            WARN,
            f"no clock exchange with robot {robot_id!r} within {timeout:g} s",
            "start salamander onboard, and run doctor with --zenoh-connect to it",
        )
    detail = (
        f"robot clock {est.offset_ns / 1e9:+.6f} s ± {est.uncertainty_ns / 1e9:.6f} s from this "
        f"host, round trip {est.rtt_ns / 1e9 * 1e3:.2f} ms"
    )
    if abs(est.offset_ns) > CLOCK_WARN_S * 1e9:
        return Check(
            name,
            WARN,
            detail + " (the stack estimates the offset, but a clock that far off can still step)",
            "run NTP (chrony or systemd-timesyncd) on both hosts",
        )
    return Check(name, OK, detail)


def run_checks(args: argparse.Namespace) -> list[Check]:
    """Every check, in bring-up order."""
    from hal import bringup
    from hal.robot import load_robot
    from salamander.common import (
        bus_driver_from_args,
        calibration_mapping,
        load_onboard_file,
        robot_id_from_args,
    )

    checks: list[Check] = []
    cfg_check, cfg = _guarded("onboard config", lambda: load_onboard_file(args.config).onboard)
    checks.append(cfg_check)
    robot_name = args.robot if args.robot != "salamander" or cfg is None else cfg.robot
    desc_check, robot = _guarded(
        "robot description", lambda: (r := load_robot(robot_name), r.load_model())[0]
    )
    if robot is not None:
        desc_check = dataclasses.replace(
            desc_check, detail=f"{robot.source}: {len(robot.joint_names)} joints, MJCF compiles"
        )
    checks.append(desc_check)
    if robot is None:
        return checks
    # The file the onboard would read: the flag, else the onboard config's calibration key.
    cal_path = args.calibration or (cfg.calibration if cfg is not None else None)
    cal_check, mapping = _guarded(
        "calibration file",
        lambda: calibration_mapping(robot.robot_id, robot.joint_names, cal_path),
    )
    if mapping == {}:
        cal_check = Check(
            "calibration file",
            WARN,
            "no joint calibration: bus drivers use identity offsets",
            "salamander calibrate joints (docs/calibration.md)",
        )
    checks.append(cal_check)
    driver_name = args.driver or (cfg.driver.name if cfg is not None else "mujoco")
    if driver_name not in ("can", "dynamixel"):
        checks.append(Check("bus", NA, f"driver {driver_name}: no bus to check"))
    else:
        args.driver, args.robot = driver_name, robot_name
        # The onboard config's driver arguments (port, channel map, ...) are what the service
        # will use; the bus flags override them.
        same = cfg is not None and cfg.driver.name == driver_name
        base = dict(cfg.driver.kwargs) if same else {}
        drv_check, driver = _guarded(
            f"{driver_name} config and servo ranges", lambda: bus_driver_from_args(args, base=base)
        )
        if driver is not None:
            drv_check = dataclasses.replace(
                drv_check, detail="buses.yaml valid, calibrated limits inside the servo ranges"
            )
        checks.append(drv_check)
        if driver is not None and driver_name == "can":
            if driver.interface == "socketcan":
                for ch in driver.channels:
                    device = driver.channel_map.get(ch, ch)
                    checks.append(bringup.check_can_link(device, driver.config.bitrate))
            else:
                checks.append(
                    Check("CAN links", NA, f"interface {driver.interface}: checked when opened")
                )
        elif driver is not None:
            checks.append(bringup.check_device_access(driver.port_name))
            checks.append(
                bringup.check_latency_timer(driver.port_name, driver.config.latency_timer_ms)
            )
        if driver is not None and checks[-1].status != FAIL:
            checks.append(check_servos(driver))
    if cfg is not None:
        link = link_config_from_args(args, cfg.link)
        for ep in link.listen:
            checks.append(check_endpoint(ep, True, args.timeout))
        for ep in link.connect:
            checks.append(check_endpoint(ep, False, args.timeout))
        args.robot = robot_name
        checks.append(check_clock_offset(link, robot_id_from_args(args), args.timeout))
    return checks


def run(args: argparse.Namespace) -> int:
    """Run the checks and print them."""
    checks = run_checks(args)
    if args.json:
        print(json.dumps([dataclasses.asdict(c) for c in checks]))
    else:
        for c in checks:
            print(f"[{c.status:>4}] {c.name}: {c.detail}")
            if c.fix:
                print(f"       fix: {c.fix}")
        failed = sum(c.status == FAIL for c in checks)
        print(f"{len(checks)} checks, {failed} failed")
    return EXIT_FAILED if any(c.status == FAIL for c in checks) else 0
