"""Fixtures of the onboard integration tests: the service over real zenoh on loopback.

``harness()`` builds an OnboardService on the MuJoCo driver in lockstep, driven tick by tick with
a LockstepClock, listening on a free loopback port, plus a second zenoh session (the test's
"offboard") connected to it, and ticks until the soft start reached the stand pose
(``stand_up=False`` skips that). Teardown closes both and asserts that no session is left open (the
suite's leak check in tests/conftest.py asserts that no thread is left behind).
"""

from __future__ import annotations

import dataclasses
import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from hal.driver import Driver
from hal.robot import RobotDescription
from onboard.config import OnboardConfig, OnboardLinkConfig, load_onboard_config
from onboard.modes import ModeDecision
from onboard.service import OnboardService, build_driver
from simulation.mocap_stream import MocapStreamConfig
from simulation.onboard_extras import simulated_robot_extras
from wire.clock import LockstepClock
from wire.link import Link, LinkConfig
from wire.protocol import (
    Command,
    EStop,
    EStopAction,
    Heartbeat,
    MocapPose,
    Role,
    Sender,
    State,
    cmd_key,
    decode,
    estop_key,
    heartbeat_key,
    mocap_key,
    state_key,
)

ROBOT_ID = "itest"
WAIT_S = 5.0  # generous bound on an eventual event (delivery over loopback); not a speed claim


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(pred: Callable[[], bool], timeout: float = WAIT_S, poll: float = 0.002) -> bool:
    """Poll ``pred`` until it is true or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll)
    return True


class Harness:
    """The service, its lockstep clock and the test's own zenoh session ("the offboard")."""

    def __init__(self, svc: OnboardService, clock: LockstepClock, peer: Link) -> None:
        self.svc = svc
        self.clock = clock
        self.peer = peer
        self.sender = Sender()
        self.states: list[State] = []
        self.heartbeats: list[Heartbeat] = []
        self.poses: list[MocapPose] = []
        peer.subscribe(state_key(ROBOT_ID), lambda _k, p: self.states.append(decode(p, State)))
        peer.subscribe(
            heartbeat_key(ROBOT_ID, "onboard"),
            lambda _k, p: self.heartbeats.append(decode(p, Heartbeat)),
        )
        peer.subscribe(
            mocap_key(ROBOT_ID, MocapStreamConfig().body),
            lambda _k, p: self.poses.append(decode(p, MocapPose)),
        )
        self.publish_cmd = peer.publisher(cmd_key(ROBOT_ID))
        self.publish_estop = peer.publisher(estop_key(ROBOT_ID))
        self.publish_heartbeat = peer.publisher(heartbeat_key(ROBOT_ID, "offboard"))

    @property
    def driver(self) -> Any:
        """The service's driver (MujocoDriver here)."""
        return self.svc.driver

    def tick(self, n: int = 1) -> ModeDecision:
        """Run ``n`` loop periods; returns the last decision."""
        decision = None
        for _ in range(n):
            decision = self.svc.tick(self.clock.tick())
        return decision  # type: ignore[return-value]

    def connect(self, arm: bool = True) -> None:
        """Tick until the test's session receives a State (both directions routed), then arm
        the robot the way an operator does (unless ``arm`` is false)."""

        def got_state() -> bool:
            self.tick()
            return bool(self.states)

        assert wait_until(got_state), "the test's zenoh session never received a State"
        if arm:
            self.estop(EStopAction.ARM)
            self.tick()
            assert self.svc.modes.armed, "the service did not arm"

    def _handled(self, validator: Any) -> int:
        return validator.accepted + validator.rejected

    def send_raw(self, buf: bytes, key: str = "cmd") -> None:
        """Publish ``buf`` on the cmd/estop/heartbeat key and wait until the service handled it."""
        svc = self.svc
        validator, publish = {
            "cmd": (svc.command_validator, self.publish_cmd),
            "estop": (svc.estop_validator, self.publish_estop),
            "heartbeat": (svc.heartbeat_validator, self.publish_heartbeat),
        }[key]
        before = self._handled(validator)
        publish(buf)
        assert wait_until(lambda: self._handled(validator) > before), f"{key} message not received"

    def command(
        self,
        left: float,
        right: float,
        spine: float = 0.0,
        flags: int = 0,
        sender: Sender | None = None,
    ) -> bool:
        """Send a Command; True if the service accepted it."""
        s = sender or self.sender
        accepted = self.svc.command_validator.accepted
        self.send_raw(s.seal(Command(left, right, spine, flags), time.time_ns()))
        return self.svc.command_validator.accepted > accepted

    def estop(self, action: EStopAction = EStopAction.ESTOP) -> None:
        """Send an EStop request (ESTOP, RESET or ARM)."""
        self.send_raw(self.sender.seal(EStop(action), time.time_ns()), "estop")

    def heartbeat(self, sender: Sender | None = None) -> None:
        """Send an offboard Heartbeat."""
        s = sender or self.sender
        self.send_raw(s.seal(Heartbeat(Role.OFFBOARD, 1.0), time.time_ns()), "heartbeat")

    def walk(self, ticks: int, left: float = 0.05, right: float = 0.05, every: int = 10) -> None:
        """Tick ``ticks`` times, sending a command every ``every`` ticks (10 Hz at 200 Hz)."""
        for k in range(ticks):
            if k % every == 0:
                assert self.command(left, right)
            self.tick()


def lockstep_config(**sections: Any) -> OnboardConfig:
    """The shipped config for the test robot id, listening on a free port, with changes."""
    cfg = load_onboard_config()
    link = OnboardLinkConfig(listen=[f"tcp/127.0.0.1:{free_port()}"])
    return dataclasses.replace(cfg, robot_id=ROBOT_ID, link=link, **sections)


@pytest.fixture
def links() -> Iterator[list[Link]]:
    """Collects Links; asserts at teardown that each was closed (the suite's leak check then
    waits for their threads)."""
    made: list[Link] = []
    yield made
    left_open = [link for link in made if not link._closed]
    for link in left_open:
        link.close()
    assert not left_open, f"{len(left_open)} zenoh session(s) left open"


@pytest.fixture
def harness(robot: RobotDescription, links: list[Link]) -> Iterator[Callable[..., Harness]]:
    """Factory: ``harness(**config sections)`` -> a started, connected Harness.

    With the mujoco driver the service gets the simulated robot's clock and mocap stream, as
    `salamander onboard` gives it (``simulated_extras=False``: the bare service).
    """
    made: list[Harness] = []

    def make(
        driver: Driver | None = None,
        arm: bool = True,
        stand_up: bool = True,
        simulated_extras: bool = True,
        **sections: Any,
    ) -> Harness:
        cfg = lockstep_config(**sections)
        if driver is None:
            driver, _ = build_driver(cfg, robot, "lockstep")
        clock = LockstepClock(cfg.period)
        svc_link = Link(cfg.link)
        peer = Link(LinkConfig(connect=list(cfg.link.listen)))
        links.extend([svc_link, peer])
        # Like `salamander onboard --driver mujoco`: the simulated robot's clock and mocap stream.
        extras = {}
        if simulated_extras and driver.name == "mujoco":
            extras = simulated_robot_extras(driver, MocapStreamConfig())
        svc = OnboardService(cfg, driver, robot, clock, svc_link, **extras)
        h = Harness(svc, clock, peer)
        made.append(h)
        svc.start()
        h.connect(arm)
        if stand_up:
            # Gait commands are taken only once the soft start reached the stand pose.
            while not svc.stand_ramp.done():
                h.tick()
        return h

    yield make
    for h in made:
        h.svc.close()
        h.peer.close()
