"""Hardware-in-the-loop rig (used by tests/hil/conftest.py): a real `salamander onboard` (MuJoCo in real time) and real offboards.

Every process runs in its own process group on a fresh 127.0.0.1 port; the test process joins
the same zenoh network to watch the state and mocap streams, to send e-stops and to relay mocap
poses (withholding or shifting them). Teardown kills every process group it started and asserts
that none is left.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest
import yaml

from offboard.config import DEFAULT_CONFIG as PLANNER_DEFAULT
from onboard.config import load_onboard_config
from salamander.commands.onboard import READY_LINE
from simulation.processes import Child, free_port
from typedconfig import read_yaml
from wire.link import Link, LinkConfig
from wire.protocol import (
    EStop,
    EStopAction,
    MocapPose,
    Mode,
    ProtocolError,
    Sender,
    State,
    decode,
    estop_key,
    mocap_key,
    state_key,
)

ROBOT_ID = "hil"
READY_TIMEOUT_S = 60.0
ONBOARD = load_onboard_config()
CMD_TIMEOUT_S = ONBOARD.modes.cmd_timeout
RATE_HZ = ONBOARD.loop.rate_hz
STATE_PERIOD_S = 1.0 / ONBOARD.loop.state_rate_hz
LEASE_S = ONBOARD.validator.lease_timeout_s
SHORT_PATH_M = 0.4
HOSTENV = Path(__file__).resolve().parent / "hostenv"


def gait_cycle_s() -> float:
    """One gait cycle of the robot (s), from robot.yaml."""
    from hal.robot import load_robot
    from onboard.locomotion.config import load_locomotion_config

    return 1.0 / load_locomotion_config(load_robot("salamander")).gait.frequency_hz


@dataclass
class Stream:
    """States and trunk positions seen by the test, with the local monotonic receive time."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    states: list[tuple[float, State]] = field(default_factory=list)
    raw_states: list[tuple[float, bytes]] = field(default_factory=list)
    poses: list[tuple[float, tuple[float, float, float]]] = field(default_factory=list)

    def states_since(self, t: float) -> list[tuple[float, State]]:
        """States received at or after monotonic time ``t``."""
        with self.lock:
            return [(rx, s) for rx, s in self.states if rx >= t]

    def poses_between(self, t0: float, t1: float) -> list[tuple[float, float, float]]:
        """Trunk positions received in [t0, t1]."""
        with self.lock:
            return [p for rx, p in self.poses if t0 <= rx <= t1]

    def last_state(self) -> State | None:
        """The newest state, if any."""
        with self.lock:
            return self.states[-1][1] if self.states else None


class Relay:
    """Forwards the onboard's trunk poses to another mocap key, optionally withheld or shifted.

    ``withhold`` drops every pose (a mocap dropout); ``drift_mps`` adds a lateral offset growing
    at that speed from the moment it is set (the robot seemingly leaving the corridor).
    """

    def __init__(self, link: Link, body: str = "relay") -> None:
        self.withhold = False
        self._drift_mps = 0.0
        self._drift_t0 = 0.0
        self.forwarded = 0
        self.body = body
        self._sender = Sender()
        self._lock = threading.Lock()
        self._publish = link.publisher(mocap_key(ROBOT_ID, body))
        link.subscribe(mocap_key(ROBOT_ID, "trunk"), self._on_pose)

    def drift(self, mps: float) -> None:
        """Start shifting poses to the left at ``mps`` m/s."""
        self._drift_t0 = time.monotonic()
        self._drift_mps = mps

    def _on_pose(self, _key: str, payload: bytes) -> None:
        if self.withhold:
            return
        try:
            msg = decode(payload, MocapPose)
        except ProtocolError:
            return
        dy = self._drift_mps * (time.monotonic() - self._drift_t0) if self._drift_mps else 0.0
        x, y, z = msg.position
        shifted = replace(msg, body=self.body, position=(x, y + dy, z))
        with self._lock:
            self._publish(self._sender.seal(shifted, time.time_ns()))
            self.forwarded += 1


class Rig:
    """One onboard, any number of offboards, and the test's own zenoh session."""

    def __init__(self, tmp: Path, children: list[Child]) -> None:
        self.tmp = tmp
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        # zenoh peers do not forward for each other: an offboard that listens to the relay
        # connects to the test's session directly, on this endpoint.
        self.test_endpoint = f"tcp/127.0.0.1:{free_port()}"
        self._children = children
        self.stream = Stream()
        self.link: Link | None = None
        self.onboard: Child | None = None
        self._sender = Sender()
        self._relay: Relay | None = None
        self.planner_config = self._planner_config()
        self.relay_config = self._planner_config(mocap_body="relay")
        # A path the robot completes in a few seconds' walk.
        self.short_config = self._planner_config(straight_length=SHORT_PATH_M, name="short")
        self.short_relay_config = self._planner_config(
            mocap_body="relay", straight_length=SHORT_PATH_M, name="short-relay"
        )
        self.n_offboards = 0

    # processes ---------------------------------------------------------------------------------
    def start_onboard(self, *extra: str, env: dict[str, str] | None = None) -> Child:
        """Start the onboard (MuJoCo, real time) and join its zenoh network."""
        child = Child(
            "onboard",
            [
                "onboard",
                "--driver",
                "mujoco",
                "--robot-id",
                ROBOT_ID,
                "--zenoh-listen",
                self.endpoint,
                *extra,
            ],
            env or _env(),
        )
        self._children.append(child)
        if not child.wait_for_line(READY_LINE, READY_TIMEOUT_S):
            pytest.fail(f"onboard did not get ready:\n{child.stderr_tail()}")
        self.onboard = child
        self.link = Link(LinkConfig(listen=[self.test_endpoint], connect=[self.endpoint]))
        self.link.subscribe(state_key(ROBOT_ID), self._on_state)
        self.link.subscribe(mocap_key(ROBOT_ID, "trunk"), self._on_pose)
        return child

    def start_offboard(
        self,
        path: str = "straight",
        controller: str = "pure-pursuit",
        config: Path | None = None,
        *extra: str,
        arm: bool = True,
        env: dict[str, str] | None = None,
    ) -> Child:
        """Start an offboard following ``path`` against the onboard (with ``--arm`` unless
        ``arm`` is false: the test is the operator; ``env``: see host_env)."""
        self.n_offboards += 1
        argv = [
            "offboard",
            "--path",
            path,
            "--controller",
            controller,
            "--config",
            str(config or self.planner_config),
            "--robot-id",
            ROBOT_ID,
            "--zenoh-connect",
            self.endpoint,
            "--json",
            *(["--arm"] if arm else []),
            *extra,
        ]
        if config in (self.relay_config, self.short_relay_config):
            argv += ["--zenoh-connect", self.test_endpoint]
        child = Child(f"offboard-{self.n_offboards}", argv, env or _env())
        self._children.append(child)
        return child

    def relay(self) -> Relay:
        """The mocap relay (offboards started with ``relay_config`` listen to it)."""
        if self._relay is None:
            assert self.link is not None, "start the onboard first"
            self._relay = Relay(self.link)
        return self._relay

    def _planner_config(
        self, mocap_body: str | None = None, straight_length: float = 20.0, name: str | None = None
    ) -> Path:
        # The shipped planner file (gains as tuned) with a straight path long enough for a test.
        data = read_yaml(PLANNER_DEFAULT)
        hl = data.setdefault("highlevel", {})
        hl.setdefault("path", {})["straight_length"] = straight_length
        if mocap_body is not None:
            off = data.setdefault("offboard", {})
            off["mocap"] = {"source": "sim", "sim": {"body": mocap_body}}
        if name is None:
            name = "" if mocap_body is None else mocap_body
        out = self.tmp / (f"planner-{name}.yaml" if name else "planner.yaml")
        out.write_text(yaml.safe_dump(data, sort_keys=False))
        return out

    # zenoh -------------------------------------------------------------------------------------
    def _on_state(self, _key: str, payload: bytes) -> None:
        rx = time.monotonic()
        with self.stream.lock:
            self.stream.raw_states.append((rx, payload))
        try:
            msg = decode(payload, State)
        except ProtocolError:
            return
        with self.stream.lock:
            self.stream.states.append((rx, msg))

    def _on_pose(self, _key: str, payload: bytes) -> None:
        rx = time.monotonic()
        try:
            msg = decode(payload, MocapPose)
        except ProtocolError:
            return
        if msg.tracked:
            with self.stream.lock:
                self.stream.poses.append((rx, msg.position))

    def send_estop(self, action: EStopAction) -> None:
        """Publish an e-stop (or reset) request."""
        assert self.link is not None
        self.link.publisher(estop_key(ROBOT_ID))(self._sender.seal(EStop(action), time.time_ns()))

    # waiting -----------------------------------------------------------------------------------
    def wait_state(
        self, predicate: Callable[[State], bool], since: float, timeout: float = 20.0
    ) -> tuple[float, State]:
        """The first state received after ``since`` that satisfies ``predicate``; fails on timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for rx, s in self.stream.states_since(since):
                if predicate(s):
                    return rx, s
            self._check_alive()
            time.sleep(0.01)
        last = self.stream.last_state()
        pytest.fail(
            f"no matching state within {timeout} s; last state: "
            f"{None if last is None else (last.mode.name, last.mode_reason)}"
        )

    def wait_mode(self, mode: Mode, since: float, timeout: float = 20.0) -> tuple[float, State]:
        """The first state in ``mode`` received after ``since``."""
        return self.wait_state(lambda s: s.mode == mode, since, timeout)

    def _check_alive(self) -> None:
        if self.onboard is not None and self.onboard.proc.poll() is not None:
            pytest.fail(f"the onboard died:\n{self.onboard.stderr_tail()}")

    def close(self) -> None:
        """Close the test's zenoh session."""
        if self.link is not None:
            self.link.close()


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def host_env(
    wall_shift_s: float | None = None,
    fsize_bytes: int | None = None,
    step_s: float | None = None,
    step_file: Path | None = None,
) -> dict[str, str]:
    """A child environment emulating another host: wall clock shifted (and stepped by ``step_s``
    once ``step_file`` exists), or a file-size limit (``tests/hil/hostenv/sitecustomize.py``)."""
    env = _env()
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HOSTENV), env.get("PYTHONPATH", "")) if p)
    if wall_shift_s is not None:
        env["SALAMANDER_TEST_WALL_SHIFT_S"] = repr(wall_shift_s)
    if fsize_bytes is not None:
        env["SALAMANDER_TEST_RLIMIT_FSIZE"] = str(fsize_bytes)
    if step_s is not None and step_file is not None:
        env["SALAMANDER_TEST_WALL_STEP_S"] = repr(step_s)
        env["SALAMANDER_TEST_WALL_STEP_FILE"] = str(step_file)
    return env


def group_alive(pgid: int) -> bool:
    """True while any process of group ``pgid`` exists."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def displacement_m(points: list[tuple[float, float, float]]) -> float:
    """Largest planar distance of any point from the first one (m)."""
    if not points:
        return math.nan
    x0, y0 = points[0][0], points[0][1]
    return max(math.hypot(x - x0, y - y0) for x, y, _ in points)


def kill_group(child: Child, sig: int) -> float:
    """Send ``sig`` to ``child``'s group; the monotonic instant it was sent."""
    t = time.monotonic()
    with contextlib.suppress(ProcessLookupError):
        os.killpg(child.pid, sig)
    return t


__all__ = [
    "CMD_TIMEOUT_S",
    "LEASE_S",
    "RATE_HZ",
    "SHORT_PATH_M",
    "STATE_PERIOD_S",
    "Relay",
    "Rig",
    "displacement_m",
    "gait_cycle_s",
    "host_env",
    "kill_group",
]
