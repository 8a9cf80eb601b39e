"""`salamander teleop`: drive the robot from the keyboard through the normal protocol.

Keys: w/s stride up/down, a/d turn left/right, q/e spine offset left/right, space stop,
g arm (the robot walks only once armed), x e-stop, r reset (leaves the robot disarmed), Esc or
Ctrl-C quit. Commands go out at ``--rate`` (10 Hz) from this process's
own session, so the lease and the watchdog apply as to any offboard; a heartbeat goes with each.
``--script "g,w*3,a,.*20,space"`` replays keys, one token per command period, without a terminal.

``--gamepad [DEVICE]`` drives from a Linux gamepad instead (evdev, default: the first
/dev/input/by-id/*-event-joystick): the left stick sets stride and turn, the right stick the
spine, a deadman button must be held to walk (released: STOP), and dedicated buttons e-stop,
arm and reset; the mapping is a YAML file (``--gamepad-map``, default
offboard/gamepad/default.yaml). DEVICE may also be a capture of input events (a file of
``struct input_event`` records), replayed at its recorded pace.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from offboard.gamepad.mapping import StrideSplit
from salamander.common import (
    UsageError,
    add_client_args,
    bounded_float,
    client_link_config,
    robot_id_from_args,
)

if TYPE_CHECKING:
    from offboard.gamepad.mapping import GamepadTeleop

STRIDE_STEP_M = 0.01
TURN_STEP_M = 0.005
SPINE_STEP_RAD = 0.05
KEYS = "w s a d q e space g x r ."
_NAMED = {"space": " ", "stop": " ", "wait": ".", "": "."}


@dataclass
class TeleopState(StrideSplit):
    """What the keys have set: mean stride and turn (m), spine offset (rad), stopped flag."""

    stride_max: float
    stride_min: float
    spine_max: float
    stride: float = 0.0
    turn: float = 0.0
    spine: float = 0.0
    stopped: bool = True

    def key(self, k: str) -> str | None:
        """Apply one key; returns "arm" / "estop" / "reset" / "quit" for the request keys."""
        if k == "w":
            self.stride += STRIDE_STEP_M
        elif k == "s":
            self.stride -= STRIDE_STEP_M
        elif k == "d":  # left stride longer than right turns right
            self.turn += TURN_STEP_M
        elif k == "a":
            self.turn -= TURN_STEP_M
        elif k == "q":
            self.spine -= SPINE_STEP_RAD
        elif k == "e":
            self.spine += SPINE_STEP_RAD
        elif k == " ":
            self.stride = self.turn = self.spine = 0.0
            self.stopped = True
            return None
        elif k == "g":
            return "arm"
        elif k == "x":
            return "estop"
        elif k == "r":
            return "reset"
        elif k in ("\x1b", "\x03"):
            return "quit"
        else:
            return None
        self.stopped = False
        self._clip()
        return None

    def _clip(self) -> None:
        lo, hi = self.stride_min, self.stride_max
        self.stride = min(max(self.stride, lo), hi)
        room = (hi - lo) / 2.0  # left/right are clipped again on their own
        self.turn = min(max(self.turn, -room), room)
        self.spine = min(max(self.spine, -self.spine_max), self.spine_max)
        self.stride, self.turn, self.spine = (
            round(v, 6) for v in (self.stride, self.turn, self.spine)
        )


def parse_script(text: str) -> list[str]:
    """Tokens of ``--script``: comma-separated keys, ``space``/``stop``, ``.``/``wait``, ``k*N``."""
    out: list[str] = []
    for raw in text.split(","):
        token, _, times = raw.strip().partition("*")
        key = _NAMED.get(token.lower(), token)
        if len(key) != 1 or key not in "wsadqe gxr.":
            raise ValueError(f"--script token {raw.strip()!r}: use one of {KEYS} (or space/wait)")
        if times and not times.isdigit():
            raise ValueError(f"--script token {raw.strip()!r}: repeat count must be an integer")
        out.extend([key] * (int(times) if times else 1))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander teleop`."""
    parser.add_argument(
        "--script",
        default=None,
        help="non-interactive: keys to replay, one per command period, e.g. "
        '"g,w*4,d,.*20,space" (g arms, x e-stops, r resets)',
    )
    parser.add_argument(
        "--rate",
        type=bounded_float("--rate", 1.0, 100.0),
        default=10.0,
        help="command rate in Hz (default 10)",
    )
    parser.add_argument(
        "--seconds",
        type=bounded_float("--seconds", 0.0, 1e7, lo_open=True),
        default=None,
        help="stop after this many seconds (with --script: keep the last command until then)",
    )
    parser.add_argument(
        "--gamepad",
        nargs="?",
        const="auto",
        default=None,
        metavar="DEVICE",
        help="drive from a gamepad (/dev/input/eventN; default: the first "
        "/dev/input/by-id/*-event-joystick; a file of recorded events is replayed): "
        "hold the deadman button to walk",
    )
    parser.add_argument(
        "--gamepad-map",
        default=None,
        metavar="FILE",
        help="gamepad mapping YAML: axes stride/turn/spine, buttons deadman/estop/arm/reset "
        "(default: offboard/gamepad/default.yaml)",
    )
    parser.add_argument("--robot", default="salamander", help="robot description (for limits)")
    add_client_args(parser)


@contextlib.contextmanager
def _cbreak(fd: int) -> Iterator[None]:
    import termios
    import tty

    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)  # keys arrive one at a time; Ctrl-C still raises KeyboardInterrupt
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)


def _keys_until(fd: int, deadline: float) -> list[str]:
    keys = []
    while True:
        left = deadline - time.monotonic()
        if left <= 0.0:
            return keys
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            data = os.read(fd, 32).decode(errors="ignore")
            keys.extend(data)


@dataclass
class _Pad:
    """The opened gamepad: its mapping and device; ``teleop`` binds them to the robot's limits."""

    gmap: object
    source: object

    def teleop(self, stride_min: float, stride_max: float, spine_max: float) -> GamepadTeleop:
        """The pure mapper, with the axis ranges the device reports where it does."""
        from offboard.gamepad.mapping import GamepadTeleop

        pad = GamepadTeleop(self.gmap, stride_min, stride_max, spine_max)  # type: ignore[arg-type]
        for role, code in pad.map.axis_codes().items():
            reported = self.source.abs_range(code)  # type: ignore[attr-defined]
            if reported is not None:
                pad.set_range(role, *reported)
        return pad


def _open_gamepad(args: argparse.Namespace) -> tuple[_Pad, object]:
    """The mapping and the event source of --gamepad; UsageError (exit 2) naming the problem."""
    from offboard.gamepad.evdev import EventSource, GamepadError, default_device
    from offboard.gamepad.mapping import load_gamepad_map

    gmap = load_gamepad_map(args.gamepad_map)  # ConfigError (exit 2) names the file and key
    try:
        device = default_device() if args.gamepad == "auto" else args.gamepad
        source = EventSource(device)
    except GamepadError as exc:
        raise UsageError(str(exc)) from None
    return _Pad(gmap, source), source


def run(args: argparse.Namespace) -> int:
    """Send commands from keys (or a script) until quit, the end of the script or --seconds."""
    from hal.robot import load_robot
    from onboard.locomotion.config import load_locomotion_config
    from onboard.modes import reason_is_disarmed
    from wire.clock_exchange import ClockExchange
    from wire.link import Link
    from wire.protocol import (
        Command,
        EStop,
        EStopAction,
        ProtocolError,
        Role,
        Sender,
        State,
        StopCause,
        cmd_key,
        decode,
        estop_key,
        state_key,
        stop_flags,
    )

    try:
        script = parse_script(args.script) if args.script is not None else None
    except ValueError as exc:
        print(f"salamander teleop: error: {exc}", file=sys.stderr)
        return 2
    pad, source = None, None
    if args.gamepad is not None:
        if script is not None:
            print(
                "salamander teleop: error: --gamepad and --script exclude each other",
                file=sys.stderr,
            )
            return 2
        pad, source = _open_gamepad(args)
    interactive = script is None and pad is None
    if interactive and not sys.stdin.isatty():
        print("salamander teleop: error: stdin is not a terminal; use --script", file=sys.stderr)
        return 2
    robot = load_robot(args.robot)
    limits = load_locomotion_config(robot).limits
    robot_id = robot_id_from_args(args)
    keys = TeleopState(limits.stride_max, limits.stride_min, limits.spine_max)
    controls: TeleopState | GamepadTeleop = keys
    if pad is not None:
        controls = pad.teleop(limits.stride_min, limits.stride_max, limits.spine_max)
    sender = Sender()
    modes_seen: list[str] = []
    last: dict[str, str] = {}
    lock = threading.Lock()

    def on_state(_key: str, payload: bytes) -> None:
        try:
            st = decode(payload, State)
        except ProtocolError:
            return
        with lock:
            last["mode"], last["reason"] = st.mode.name, st.mode_reason
            if not modes_seen or modes_seen[-1] != st.mode.name:
                modes_seen.append(st.mode.name)

    period = 1.0 / args.rate
    sent = 0
    fd = sys.stdin.fileno()
    with (
        Link(client_link_config(args)) as link,
        _cbreak(fd) if interactive else contextlib.nullcontext(),
    ):
        link.subscribe(state_key(robot_id), on_state)
        pub_cmd = link.publisher(cmd_key(robot_id), urgent=True)
        pub_estop = link.publisher(estop_key(robot_id), urgent=True, must_arrive=True)
        # Heartbeats with echoes: the onboard ages our commands through its estimate of our clock.
        clock = ClockExchange(link, robot_id, sender, Role.OFFBOARD)
        if interactive:
            print(f"teleop on {cmd_key(robot_id)}: {KEYS} (Esc quits)", file=sys.stderr)
        t0 = time.monotonic()
        k = 0
        quit_ = False
        try:
            while not quit_:
                deadline = t0 + (k + 1) * period
                if args.seconds is not None and deadline - t0 > args.seconds:
                    break
                if source is not None:
                    for request in controls.feed(source.read_until(deadline)):  # type: ignore[union-attr]
                        action = EStopAction[request.upper()]  # estop, arm, reset
                        pub_estop(sender.seal(EStop(action), time.time_ns()))
                    pressed = []
                    quit_ = source.ended and args.seconds is None
                elif interactive:
                    pressed = _keys_until(fd, deadline)
                else:
                    if k >= len(script) and args.seconds is None:  # type: ignore[arg-type]
                        break
                    pressed = [script[k]] if k < len(script) else []  # type: ignore[index]
                    time.sleep(max(deadline - time.monotonic(), 0.0))
                for key in pressed:
                    request = keys.key(key)
                    if request == "quit":
                        quit_ = True
                    elif request is not None:
                        action = EStopAction[request.upper()]  # arm, estop, reset
                        pub_estop(sender.seal(EStop(action), time.time_ns()))
                flags = stop_flags(StopCause.OPERATOR) if controls.stopped else 0
                cmd = Command(controls.left, controls.right, controls.spine, flags)
                pub_cmd(sender.seal(cmd, time.time_ns()))
                clock.send_heartbeat()
                sent += 1
                k += 1
                if interactive or (source is not None and sys.stderr.isatty()):
                    with lock:
                        mode = last.get("mode", "?")
                        if reason_is_disarmed(last.get("reason", "")):
                            arm = "g" if interactive else controls.map.buttons.arm  # type: ignore[union-attr]
                            mode += f" disarmed ({arm} arms)"
                    print(
                        f"\rleft {controls.left:+.3f} m  right {controls.right:+.3f} m  spine "
                        f"{controls.spine:+.2f} rad  {'STOP ' if controls.stopped else ''}mode {mode}   ",
                        end="",
                        file=sys.stderr,
                        flush=True,
                    )
        except KeyboardInterrupt:
            pass
        finally:
            if source is not None:
                source.close()
        # Leave the robot standing rather than waiting for the watchdog.
        pub_cmd(sender.seal(Command(0.0, 0.0, 0.0, stop_flags(StopCause.OPERATOR)), time.time_ns()))
        time.sleep(0.05)
    with lock:
        summary = {"sent": sent, "modes_seen": list(modes_seen), "last_mode": last.get("mode")}
    if interactive:
        print(file=sys.stderr)
    else:
        print(json.dumps(summary), flush=True)
    return 0
