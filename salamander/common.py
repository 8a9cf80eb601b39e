"""Flags shared by subcommands (one helper per group, like zenoh's common args)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from onboard.config import OnboardConfig
    from simulation.mocap_stream import MocapStreamConfig
    from wire.link import LinkConfig


class UsageError(Exception):
    """A flag value that parsed but is not allowed (e.g. outside the robot's ranges): exit code 2."""


def bounded_float(
    name: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False
) -> Callable[[str], float]:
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
    parser.add_argument(
        "--robot",
        default="salamander",
        help="robot description name or path to robot.yaml (default: salamander)",
    )


def add_rate_arg(parser: argparse.ArgumentParser, default: float = 200.0) -> None:
    """--rate: the onboard control rate."""
    parser.add_argument(
        "--rate",
        type=bounded_float("--rate", 10.0, 1000.0),
        default=default,
        help=f"control rate in Hz (default {default:g})",
    )


def add_robot_id_arg(parser: argparse.ArgumentParser) -> None:
    """--robot-id: the id under which the robot's zenoh keys live (default: robot.yaml's)."""
    parser.add_argument(
        "--robot-id",
        default=None,
        help="robot id in the zenoh keys salamander/<id>/... "
        "(default: the config's robot_id, else robot.yaml's)",
    )


#: the identity each command's role uses on a secure link ({id}: the robot id)
ROLE_IDENTITY = {
    "robot": "robot-{id}",
    "planner": "planner-{id}",
    "operator": "operator",
    "observer": "observer",
    "router": "router",
}


def add_zenoh_args(parser: argparse.ArgumentParser, role: str | None = None) -> None:
    """--zenoh-listen / --zenoh-connect / --zenoh-mode, and --secure / --identity: the robot
    link's zenoh session; ``role`` picks the identity --secure uses by default."""
    group = parser.add_argument_group(
        "zenoh link (loopback by default, multicast and gossip scouting off)"
    )
    group.add_argument(
        "--zenoh-listen",
        action="append",
        default=None,
        metavar="EP",
        help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable; "
        "replaces the config's list)",
    )
    group.add_argument(
        "--zenoh-connect",
        action="append",
        default=None,
        metavar="EP",
        help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable; "
        "replaces the config's list)",
    )
    group.add_argument(
        "--zenoh-mode",
        choices=("peer", "client"),
        default=None,
        help="zenoh session mode (default: the config's, else peer; client behind a router)",
    )
    if role is None:
        return
    parser.set_defaults(link_role=role)
    default = ROLE_IDENTITY[role].format(id="<robot id>")
    group.add_argument(
        "--secure",
        default=None,
        metavar="DIR",
        help="mutual TLS with the keys in DIR (`salamander keys init`) and zenoh's access control "
        "by role; tcp/ endpoints become tls/ (default: the config's link.security.dir, else "
        "plaintext). docs/security.md",
    )
    group.add_argument(
        "--identity",
        default=None,
        metavar="NAME",
        help=f"identity (certificate) in DIR to use (default: {default})",
    )


def check_endpoint(where: str, ep: str) -> str:
    """``ep`` if it is ``<proto>/<host>:<port>``; else ConfigError naming ``where``."""
    from typedconfig import ConfigError

    proto, _, rest = ep.partition("/")
    host, _, port = rest.rpartition(":")
    if not proto or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            where, "", f"{ep!r} is not an endpoint; use e.g. tcp/127.0.0.1:7447 (port 1..65535)"
        )
    return ep


def add_insecure_arg(parser: argparse.ArgumentParser, notice: str) -> None:
    """--insecure: accept a plaintext endpoint off loopback (``notice``: where that is said)."""
    parser.add_argument(
        "--insecure",
        action="store_true",
        help=f"allow a plaintext, unauthenticated link on a non-loopback endpoint ({notice}); "
        "without it such an endpoint needs --secure DIR",
    )


def check_exposure(link: LinkConfig) -> None:
    """ConfigError unless every endpoint is on loopback, the link is secure, or --insecure."""
    from typedconfig import ConfigError
    from wire.security import is_loopback

    if link.security.dir is not None or link.security.insecure:
        return
    exposed = [ep for ep in (*link.listen, *link.connect) if not is_loopback(ep)]
    if exposed:
        raise ConfigError(
            "--zenoh-listen/--zenoh-connect",
            "",
            f"refusing the plaintext, unauthenticated endpoint(s) {', '.join(exposed)}: anyone "
            "who reaches them could command the robot. Pass --secure DIR (keys from `salamander "
            "keys init DIR --robot-id ID`, docs/security.md), or --insecure to accept an open "
            "link, or use a 127.0.0.1 endpoint",
        )


def link_config_from_args(
    args: argparse.Namespace,
    base: LinkConfig | None = None,
    default_connect: tuple[str, ...] = (),
    robot_id: str | None = None,
) -> LinkConfig:
    """A LinkConfig from ``base`` (or defaults) with the zenoh and security flags of ``args``.

    With no ``base``, the session listens nowhere and connects to ``default_connect``. On a
    secure link without an identity, the command's role picks one (for robot and planner with
    ``robot_id``, by default --robot-id or robot.yaml's).
    Endpoints are checked to be ``<proto>/<host>:<port>``; a bad one raises ConfigError.
    """
    import dataclasses

    from wire.link import LinkConfig

    cfg = base if base is not None else LinkConfig(connect=list(default_connect))
    changes: dict[str, object] = {}
    for flag, attr in (("--zenoh-listen", "zenoh_listen"), ("--zenoh-connect", "zenoh_connect")):
        eps = getattr(args, attr, None)
        if eps is None:
            continue
        for ep in eps:
            check_endpoint(flag, ep)
        changes[attr.removeprefix("zenoh_")] = list(eps)
    mode = getattr(args, "zenoh_mode", None)
    if mode is not None:
        changes["mode"] = mode
    cfg = dataclasses.replace(cfg, **changes) if changes else cfg
    return _with_security(args, cfg, robot_id)


def _with_security(args: argparse.Namespace, cfg: LinkConfig, robot_id: str | None) -> LinkConfig:
    """``cfg`` with --secure / --identity / --insecure applied and the role's identity filled in."""
    import dataclasses

    from typedconfig import ConfigError

    sec = cfg.security
    changes: dict[str, object] = {}
    for attr, field_name in (("secure", "dir"), ("identity", "identity"), ("insecure", "insecure")):
        value = getattr(args, attr, None)
        if value not in (None, False):
            changes[field_name] = value
    sec = dataclasses.replace(sec, **changes) if changes else sec
    if sec.identity is not None and sec.dir is None:
        raise ConfigError("--identity", "", "an identity needs a keys directory: add --secure DIR")
    if sec.dir is not None and sec.insecure:
        raise ConfigError("--insecure", "", "--insecure and --secure exclude each other")
    role = getattr(args, "link_role", None)
    if sec.dir is not None and sec.identity is None and role is not None:
        template = ROLE_IDENTITY[role]
        if "{id}" in template:
            template = template.format(id=robot_id or robot_id_from_args(args))
        sec = dataclasses.replace(sec, identity=template)
    return dataclasses.replace(cfg, security=sec) if sec is not cfg.security else cfg


def add_driver_args(parser: argparse.ArgumentParser, default: str | None = "mujoco") -> None:
    """--driver NAME and --realtime/--lockstep (the fake driver's clock mode)."""
    from hal.registry import DRIVERS

    parser.add_argument(
        "--driver",
        choices=sorted(DRIVERS),
        default=default,
        help=f"HAL driver (default: {default or 'the config file'})",
    )
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument(
        "--realtime",
        dest="clock_mode",
        action="store_const",
        const="realtime",
        default=None,
        help="run in real time (default for every driver)",
    )
    clock.add_argument(
        "--lockstep",
        dest="clock_mode",
        action="store_const",
        const="lockstep",
        help="mujoco only: advance the simulation one period per tick, as fast as the CPU allows",
    )


DEFAULT_ONBOARD_ENDPOINT = "tcp/127.0.0.1:7447"
ENDPOINT_ENV = "SALAMANDER_ENDPOINT"


def default_endpoint() -> str:
    """Where the local robot listens: ``$SALAMANDER_ENDPOINT`` if set, else tcp/127.0.0.1:7447.

    `salamander demo` listens there when it is free; monitor, estop, teleop and arm connect
    there when no --zenoh-connect is given.
    """
    import os

    ep = os.environ.get(ENDPOINT_ENV)
    return DEFAULT_ONBOARD_ENDPOINT if not ep else check_endpoint(f"${ENDPOINT_ENV}", ep)


def robot_id_from_args(args: argparse.Namespace) -> str:
    """``--robot-id`` if given (validated), else the robot description's id."""
    from typedconfig import ConfigError
    from wire.protocol.keys import validate_name

    rid = getattr(args, "robot_id", None)
    if rid is None:
        from hal.robot import load_robot

        rid = load_robot(getattr(args, "robot", None) or "salamander").robot_id
    try:
        return validate_name(rid)
    except ValueError as exc:
        raise ConfigError("--robot-id", "", str(exc)) from None


def add_client_args(parser: argparse.ArgumentParser, role: str = "operator") -> None:
    """Flags of the tools that talk to a running onboard: --robot-id and the zenoh flags."""
    add_robot_id_arg(parser)
    add_zenoh_args(parser, role)


def client_link_config(args: argparse.Namespace) -> LinkConfig:
    """A session that connects to the onboard (default: :func:`default_endpoint`), listens nowhere."""
    return link_config_from_args(args, default_connect=(default_endpoint(),))


PATH_HELP = "straight, sine, circle, figure-8, or a waypoint CSV file (x,y)"
CONTROLLER_HELP = (
    "pi, pure-pursuit, pure-pursuit-integral, sac, sac-ic, sac-ic-paper, or an .onnx policy file"
)


def add_path_controller_args(
    parser: argparse.ArgumentParser, path: str | None = None, controller: str | None = None
) -> None:
    """--path and --controller (required unless a default is given)."""
    for flag, default, text in (
        ("--path", path, PATH_HELP),
        ("--controller", controller, CONTROLLER_HELP),
    ):
        if default is None:
            parser.add_argument(flag, required=True, help=text)
        else:
            parser.add_argument(flag, default=default, help=f"{text} (default: {default})")


BUS_DRIVERS = ("can", "dynamixel")


def add_bus_args(parser: argparse.ArgumentParser, required: bool = True) -> None:
    """--driver can|dynamixel and the flags that say where the bus is (bring-up tools)."""
    parser.add_argument(
        "--driver",
        choices=BUS_DRIVERS,
        required=required,
        default=None,
        help="bus driver: can (MIT-mode motors, python-can) or dynamixel (Protocol 2.0 serial)",
    )
    add_robot_args(parser)
    group = parser.add_argument_group("bus (defaults: the robot's buses.yaml)")
    group.add_argument("--buses", default=None, metavar="FILE", help="bus configuration YAML")
    group.add_argument(
        "--calibration",
        default=None,
        metavar="FILE",
        help="joint calibration (default: calibration/robots/<robot_id>.yaml when it exists)",
    )
    group.add_argument(
        "--interface", default=None, help="can: python-can interface (socketcan, pcan, virtual...)"
    )
    group.add_argument(
        "--channel",
        action="append",
        default=None,
        metavar="NAME=DEVICE",
        help="can: open configured channel NAME on DEVICE, e.g. can0=can2 (repeatable)",
    )
    group.add_argument("--port", default=None, help="dynamixel: serial device, e.g. /dev/ttyUSB0")
    group.add_argument("--baudrate", type=int, default=None, help="dynamixel: baud rate")


def calibration_mapping(robot_id: str, joint_names: tuple[str, ...], path: str | None) -> dict:
    """``{joint: {"direction", "offset"}}`` from the calibration file (or {} without one).

    The default file is used when it exists; an explicitly given one must exist.
    """
    from hal.calibration import joint_mapping, read_calibration

    return joint_mapping(read_calibration(robot_id, joint_names, path))


def bus_driver_from_args(
    args: argparse.Namespace, period: float = 0.005, base: dict | None = None
) -> object:
    """The bus driver (created, not opened) that the bring-up flags describe.

    ``base``: constructor arguments to start from (e.g. the onboard config's ``driver.kwargs``);
    the flags override them.
    """
    from hal.registry import create_driver
    from hal.robot import load_robot
    from typedconfig import ConfigError

    robot = load_robot(args.robot)
    kwargs: dict[str, object] = dict(base or {})
    mapping = calibration_mapping(robot.robot_id, robot.joint_names, args.calibration)
    if mapping or "calibration" not in kwargs:
        kwargs["calibration"] = mapping
    if args.buses is not None:
        kwargs["config"] = args.buses
    if args.driver == "can":
        if args.interface is not None:
            kwargs["interface"] = args.interface
        channel_map = dict(kwargs.get("channel_map") or {})  # type: ignore[call-overload]
        for item in args.channel or ():
            name, sep, device = item.partition("=")
            if not sep or not name or not device:
                raise ConfigError("--channel", "", f"{item!r} is not NAME=DEVICE, e.g. can0=can2")
            channel_map[name] = device
        kwargs["channel_map"] = channel_map
    else:
        if args.port is not None:
            kwargs["port"] = args.port
        if args.baudrate is not None:
            kwargs["baudrate"] = args.baudrate
    return create_driver(args.driver, robot=robot, period=period, **kwargs)


FOXGLOVE_PORT = 8765


def add_foxglove_args(parser: argparse.ArgumentParser) -> None:
    """--foxglove [PORT] and --foxglove-host: serve the telemetry channels live (read-only)."""
    group = parser.add_argument_group("live view (Foxglove WebSocket, read-only; extra: foxglove)")
    group.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=FOXGLOVE_PORT,
        default=None,
        metavar="PORT",
        help=f"serve the logged channels and the Foxglove views (frames, path, trajectory, "
        f"joints, modes) on ws://HOST:PORT (default port {FOXGLOVE_PORT}; 0: any free one); "
        "clients cannot publish: there is no command channel",
    )
    group.add_argument(
        "--foxglove-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address the Foxglove server binds to (default 127.0.0.1, loopback only)",
    )


def start_foxglove(args: argparse.Namespace, name: str) -> object | None:
    """The LiveServer that ``--foxglove`` asks for (None without the flag); UsageError (exit 2)
    when the foxglove-sdk package is missing or the port cannot be used."""
    port = getattr(args, "foxglove", None)
    if port is None:
        return None
    if not 0 <= port < 65536:
        raise UsageError(f"--foxglove port {port} is out of range; allowed 0..65535")
    from onboard.foxglove_live import LiveServer, LiveServerError
    from onboard.foxglove_view import FoxgloveMissingError

    try:
        server = LiveServer(port, args.foxglove_host, name)
    except (FoxgloveMissingError, LiveServerError) as exc:
        raise UsageError(str(exc)) from None
    print(f"foxglove: {server.url} (read-only)", file=__import__("sys").stderr, flush=True)
    return server


def _video_size(text: str) -> tuple[int, int]:
    w, _, h = text.lower().partition("x")
    if not (w.isdigit() and h.isdigit()) or not (16 <= int(w) <= 3840 and 16 <= int(h) <= 2160):
        raise argparse.ArgumentTypeError(
            f"--video-size must be WIDTHxHEIGHT within 16x16..3840x2160, got {text!r}"
        )
    if int(w) % 8 or int(h) % 8:
        raise argparse.ArgumentTypeError(
            f"--video-size: width and height must be multiples of 8, got {text!r}"
        )
    return int(w), int(h)


def add_view_args(parser: argparse.ArgumentParser) -> None:
    """--viewer, --video FILE.mp4, --video-size WxH, --video-fps: watch or film the simulation."""
    group = parser.add_argument_group("watch or film the simulated robot")
    group.add_argument(
        "--viewer",
        action="store_true",
        help="open MuJoCo's viewer on the walking robot, in real time, with the path and the "
        "trajectory drawn on the floor; needs a display: exit 2 without one",
    )
    group.add_argument(
        "--video",
        default=None,
        metavar="FILE.mp4",
        help="render offscreen (EGL or OSMesa when there is no display, chosen automatically; "
        "MUJOCO_GL overrides) to an H.264 mp4 with the path and trajectory drawn (extra: video); "
        "the demo films its run re-simulated from the offboard's log after it ends",
    )
    group.add_argument(
        "--video-size",
        type=_video_size,
        default=(640, 480),
        metavar="WxH",
        help="video frame size in pixels (default 640x480)",
    )
    group.add_argument(
        "--video-fps",
        type=bounded_float("--video-fps", 1.0, 120.0),
        default=30.0,
        help="video frames per second of simulated time (default 30)",
    )


def view_hooks(args: argparse.Namespace, path_xy: object) -> object | None:
    """The driver step hook that --viewer/--video ask for (None without them); UsageError
    (exit 2) when there is no display for --viewer, or no encoder or OpenGL for --video.

    Call before MuJoCo is first imported, so that the OpenGL back end can still be chosen.
    """
    if not getattr(args, "viewer", False) and not getattr(args, "video", None):
        return None
    from simulation.video import Hooks, RenderError, VideoWriter, Viewer, choose_gl_backend

    choose_gl_backend()
    hooks: list[object] = []
    try:
        if args.viewer:
            hooks.append(Viewer(path_xy))  # type: ignore[arg-type]
        if args.video:
            w, h = args.video_size
            hooks.append(VideoWriter(args.video, path_xy, width=w, height=h, fps=args.video_fps))  # type: ignore[arg-type]
    except RenderError as exc:
        raise UsageError(str(exc)) from None
    return Hooks(hooks)


@dataclass(frozen=True)
class OnboardFile:
    """An onboard config file: the robot service's config and the simulated mocap stream's
    ``sim_mocap`` section (used only when the driver is mujoco)."""

    onboard: OnboardConfig
    sim_mocap: MocapStreamConfig


def load_onboard_file(path: str | Path | None = None) -> OnboardFile:
    """Load and check an onboard config file (the shipped default when ``path`` is None).

    Raises ConfigError naming the file and the dotted key.
    """
    from onboard.config import DEFAULT_CONFIG, load_onboard_config
    from simulation.mocap_stream import SECTION, load_stream_config
    from typedconfig import read_yaml

    p = Path(path) if path is not None else DEFAULT_CONFIG
    return OnboardFile(
        load_onboard_config(p, attached=(SECTION,)), load_stream_config(read_yaml(p), str(p))
    )


def add_json_arg(
    parser: argparse.ArgumentParser, help: str = "print one JSON object on stdout"
) -> None:
    """--json: print machine-readable output (``help`` says what it holds)."""
    parser.add_argument("--json", action="store_true", help=help)


def add_log_arg(parser: argparse.ArgumentParser, help: str) -> None:
    """--log DIR: the directory of the MCAP log(s) (``help`` says which)."""
    parser.add_argument("--log", default=None, metavar="DIR", help=help)


def add_seconds_max_arg(parser: argparse.ArgumentParser, what: str = "seconds of walking") -> None:
    """--seconds-max: give up on the path after this long (default: the planner config's)."""
    parser.add_argument(
        "--seconds-max",
        type=bounded_float("--seconds-max", 0.0, 36000.0, lo_open=True),
        default=None,
        help=f"give up after this many {what} (default: the planner config's loop.seconds_max)",
    )
