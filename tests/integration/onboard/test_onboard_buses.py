"""The onboard loop in real time on the emulated buses: CAN (python-can virtual) and Dynamixel (pty).

The emulators run in this process (python-can's virtual bus only works inside one process), the
service runs ``run()`` on a RealClock in a thread, and the test commands it over real zenoh for
several seconds, then injects a bus fault: FAULT latched, torque off, the fault in the state.
"""

from __future__ import annotations

import dataclasses
import threading
import time

import pytest

from hal.robot import RobotDescription
from onboard.config import DriverConfig
from onboard.service import OnboardService
from onboard.stand_ramp import StandRampConfig
from tests.contract.rigs import BUILDERS
from tests.integration.onboard.conftest import ROBOT_ID, lockstep_config, wait_until
from wire.clock import RealClock
from wire.link import Link, LinkConfig
from wire.protocol import (
    Command,
    EStop,
    EStopAction,
    Mode,
    Sender,
    State,
    cmd_key,
    decode,
    estop_key,
    state_key,
)

WALK_S = 3.0
FAULTS = {"can": ("no_reply", "RH_knee"), "dynamixel": ("hardware_error", "LF_roll")}


@pytest.mark.parametrize("name", ["can", "dynamixel"])
def test_onboard_walks_on_the_emulated_bus_and_latches_fault(
    name: str, robot: RobotDescription, links: list[Link]
) -> None:
    rig = BUILDERS[name](robot)
    # A short soft start, so the walk part of the run is not spent standing up.
    cfg = dataclasses.replace(
        lockstep_config(stand=StandRampConfig(ramp_s=0.2)), driver=DriverConfig(name=name)
    )
    svc_link = Link(cfg.link)
    peer = Link(LinkConfig(connect=list(cfg.link.listen)))
    links.extend([svc_link, peer])
    svc = OnboardService(cfg, rig.driver, robot, RealClock(cfg.period), svc_link)
    states: list[State] = []
    peer.subscribe(state_key(ROBOT_ID), lambda _k, p: states.append(decode(p, State)))
    publish = peer.publisher(cmd_key(ROBOT_ID))
    sender = Sender()
    loop = threading.Thread(target=svc.run, name=f"onboard-{name}")
    try:
        svc.start()
        loop.start()
        assert wait_until(lambda: bool(states)), "no state from the onboard"
        peer.publisher(estop_key(ROBOT_ID))(sender.seal(EStop(EStopAction.ARM), time.time_ns()))
        assert wait_until(lambda: svc.modes.armed), "the onboard did not arm"

        def command_for(seconds: float, until=None) -> set[Mode]:
            modes = set()
            end = time.monotonic() + seconds
            while time.monotonic() < end and not (until and until()):
                publish(sender.seal(Command(0.04, 0.04, 0.05), time.time_ns()))
                modes.add(svc.modes.mode)
                time.sleep(0.05)
            return modes

        seen = command_for(WALK_S)
        assert Mode.WALK in seen
        assert svc.modes.mode is Mode.WALK, svc.modes.reason
        assert not svc.faults
        assert svc.ticks > WALK_S * cfg.loop.rate_hz / 2  # it kept ticking on the bus

        fault, joint = FAULTS[name]
        rig.inject(fault, joint)
        command_for(5.0, until=lambda: svc.modes.mode is Mode.FAULT)
        assert svc.modes.mode is Mode.FAULT
        assert rig.wait_torque_off()
        assert wait_until(lambda: states[-1].mode is Mode.FAULT)
        assert any(joint in f for f in states[-1].faults), states[-1].faults
        command_for(0.5)
        assert svc.modes.mode is Mode.FAULT  # latched
    finally:
        svc.stop()
        if loop.is_alive():
            loop.join(timeout=10)
        svc.close()
        peer.close()
        for stop in rig.teardown:
            stop()


def test_per_bus_diagnostics_are_logged_with_the_state(
    robot: RobotDescription, links: list[Link], tmp_path
) -> None:
    from wire.clock import LockstepClock
    from wire.telemetry import Recorder, read_log

    rig = BUILDERS["can"](robot)
    cfg = dataclasses.replace(lockstep_config(), driver=DriverConfig(name="can"))
    svc_link = Link(cfg.link)
    links.append(svc_link)
    log_path = tmp_path / "onboard.mcap"
    clock = LockstepClock(cfg.period)
    svc = OnboardService(cfg, rig.driver, robot, clock, svc_link, Recorder(log_path))
    try:
        svc.start()
        for _ in range(20):
            svc.tick(clock.tick())
    finally:
        svc.close()
        for stop in rig.teardown:
            stop()
    buses = [m for channel, _t, m in read_log(log_path) if channel == "/bus"]
    assert buses, "no /bus records in the log"
    last = buses[-1]
    assert set(last) == {"can0", "can1"}
    for stats in last.values():
        assert stats["rx"] > 0 and stats["tx"] >= stats["rx"]
        assert stats["timeouts"] == 0 and stats["stray"] == 0
        assert stats["latency_p50_s"] is not None
