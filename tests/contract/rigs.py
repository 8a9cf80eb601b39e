"""Rigs of the driver contract suite: each registered driver built with its emulator.

A rig is the driver (created through the registry) plus the hooks the contract needs: inject one
of the driver's faults on a joint, tell whether torque is off everywhere, clear faults. Teardown
closes everything and asserts that no thread is left running and that pty fds are closed.
"""

from __future__ import annotations

import dataclasses
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hal.driver import Driver
from hal.registry import create_driver
from hal.robot import RobotDescription

DRIVER_NAMES = ("mujoco", "can", "dynamixel")

# Every fault each rig can inject; the contract runs each one.
FAULTS: dict[str, tuple[str, ...]] = {
    "mujoco": ("servo_fault",),
    "can": ("no_reply", "wrong_id", "garbage", "error_frame"),
    "dynamixel": ("crc_error", "missing_servo", "hardware_error"),
}

# How close a joint must settle to its target in the round-trip test (rad). The simulator carries
# the robot's weight with finite servo stiffness; the emulators only quantise.
ROUND_TRIP_TOL = {"mujoco": 0.05, "can": 0.005, "dynamixel": 0.005}


@dataclass
class Rig:
    """A driver with its emulator and the hooks the contract tests use."""

    name: str
    driver: Driver
    inject: Callable[[str, str], None]
    torque_off: Callable[[], bool]
    clear_faults: Callable[[], None]
    teardown: list[Callable[[], None]] = field(default_factory=list)
    fds: tuple[int, ...] = ()

    def tick(self, targets: np.ndarray) -> Any:
        """One control tick: write targets, read the state."""
        self.driver.write_targets(targets)
        return self.driver.read_state()

    def wait_torque_off(self, timeout: float = 2.0) -> bool:
        """Whether torque is off everywhere, allowing the emulator thread to catch up.

        Torque-off frames are fire-and-forget broadcasts; the emulator may process them a moment
        after the driver returns. This waits for an eventual state; it asserts no speed.
        """
        deadline = time.monotonic() + timeout
        while not self.torque_off():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        return True


def _midpoints(robot: RobotDescription) -> dict[str, float]:
    return {
        n: 0.5 * (lo + hi)
        for n, lo, hi in zip(robot.joint_names, robot.lower, robot.upper, strict=True)
    }


def _mujoco_rig(robot: RobotDescription) -> Rig:
    driver: Any = create_driver("mujoco", robot=robot, period=0.005, mode="lockstep")
    return Rig(
        name="mujoco",
        driver=driver,
        inject=lambda _fault, joint: driver.inject_fault(joint, "injected by the contract test"),
        torque_off=lambda: not driver.sim.torque,
        clear_faults=lambda: None,
    )


def _can_rig(robot: RobotDescription) -> Rig:
    from hal.drivers.can import load_can_config
    from hal.emulators.can_motor import MotorFault, emulate_driver_buses

    # The emulator shares two cores with the test; a generous reply timeout keeps a slow tick
    # from looking like a missing motor.
    cfg = dataclasses.replace(load_can_config(robot), interface="virtual", reply_timeout=0.05)
    tag = uuid.uuid4().hex[:8]
    driver: Any = create_driver(
        "can",
        robot=robot,
        period=0.005,
        config=cfg,
        channel_map={ch: f"contract-{tag}-{ch}" for ch in ("can0", "can1")},
    )
    buses = emulate_driver_buses(driver, initial=_midpoints(robot))
    for bus in buses.values():
        bus.start()
    by_joint = {m.joint: (buses[m.channel], m.can_id) for m in driver.motors}
    kinds = {
        "no_reply": MotorFault.NO_REPLY,
        "wrong_id": MotorFault.WRONG_ID,
        "garbage": MotorFault.GARBAGE,
        "error_frame": MotorFault.ERROR_FRAME,
    }

    def inject(fault: str, joint: str) -> None:
        bus, can_id = by_joint[joint]
        bus.set_fault(can_id, kinds[fault])

    def clear() -> None:
        for bus in buses.values():
            for can_id in bus.motors:
                bus.set_fault(can_id, None)

    def torque_off() -> bool:
        return not any(m.motor_mode for bus in buses.values() for m in bus.motors.values())

    rig = Rig("can", driver, inject, torque_off, clear)
    rig.teardown = [bus.stop for bus in buses.values()]
    return rig


def _dynamixel_rig(robot: RobotDescription) -> Rig:
    from hal.emulators.dynamixel_chain import EmulatedDynamixelChain

    mid = _midpoints(robot)
    chain = EmulatedDynamixelChain(
        robot.servo_ids,
        dt=0.005,
        initial={robot.servo_ids[i]: mid[n] for i, n in enumerate(robot.joint_names)},
    ).start()
    driver: Any = create_driver("dynamixel", robot=robot, period=0.005, port=chain.port)
    ids = dict(zip(robot.joint_names, robot.servo_ids, strict=True))

    def inject(fault: str, joint: str) -> None:
        servo = chain.servos[ids[joint]]
        if fault == "crc_error":
            servo.crc_fault = True
        elif fault == "missing_servo":
            servo.missing = True
        else:
            servo.set_hardware_error(1 << 5)  # overload

    def clear() -> None:
        for servo in chain.servos.values():
            servo.crc_fault = servo.missing = False
            servo.set_hardware_error(0)

    def torque_off() -> bool:
        return not any(s.torque_on for s in chain.servos.values())

    rig = Rig("dynamixel", driver, inject, torque_off, clear)
    rig.teardown = [chain.stop]
    rig.fds = chain.fds
    return rig


BUILDERS: dict[str, Callable[[RobotDescription], Rig]] = {
    "mujoco": _mujoco_rig,
    "can": _can_rig,
    "dynamixel": _dynamixel_rig,
}
