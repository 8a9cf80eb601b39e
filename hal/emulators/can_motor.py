"""Emulated MIT-mode motor nodes on a python-can bus (the motor side of hal/drivers/can.py).

One :class:`EmulatedMitBus` serves every motor on one channel from a thread. python-can's
``virtual`` interface only connects buses of one process, so the emulator runs in the test's
process. Motor dynamics are first order, stepped by a fixed ``dt`` per command, so runs are
deterministic. Faults are switched per motor with :meth:`EmulatedMitBus.set_fault`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from enum import Enum
from typing import Any

from hal.drivers.mit_protocol import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    ZERO_POSITION,
    MitReply,
    MotorModel,
    pack_reply,
    unpack_command,
)


class MotorFault(Enum):
    """Switchable misbehaviour of one emulated motor."""

    NO_REPLY = "no_reply"  # processes commands, never answers
    WRONG_ID = "wrong_id"  # answers with another motor id in byte 0
    GARBAGE = "garbage"  # answers with a 3-byte frame
    ERROR_FRAME = "error_frame"  # puts a CAN error frame on the bus instead of a reply


@dataclass
class EmulatedMotor:
    """State of one motor: pure first-order position dynamics towards the commanded position."""

    can_id: int
    model: MotorModel
    position: float = 0.0  # rad, motor frame (relative to the stored zero)
    velocity: float = 0.0
    torque: float = 0.0
    motor_mode: bool = False
    time_constant: float = 0.02  # s
    fault: MotorFault | None = None

    def step(self, frame: bytes, dt: float) -> None:
        """Apply one received frame: a special frame or a command advancing the motor by ``dt``."""
        if frame == ENTER_MOTOR_MODE:
            self.motor_mode = True
        elif frame == EXIT_MOTOR_MODE:
            self.motor_mode = False
            self.velocity = self.torque = 0.0
        elif frame == ZERO_POSITION:
            self.position = 0.0
        elif len(frame) == 8 and self.motor_mode:
            cmd = unpack_command(frame, self.model)
            alpha = 1.0 - math.exp(-dt / self.time_constant)
            new = self.position + alpha * (cmd.position - self.position)
            self.velocity = (new - self.position) / dt
            self.torque = max(
                -self.model.t_max, min(self.model.t_max, cmd.kp * (cmd.position - self.position))
            )
            self.position = new

    def reply(self) -> bytes:
        """The reply frame describing the present state."""
        return pack_reply(
            MitReply(self.can_id, self.position, self.velocity, self.torque), self.model
        )


class EmulatedMitBus:
    """Serves the motors of one CAN channel from a thread; a context manager."""

    def __init__(
        self,
        channel: str,
        motors: dict[int, MotorModel],
        *,
        interface: str = "virtual",
        dt: float = 0.005,
        host_id: int = 0,
        initial: dict[int, float] | None = None,
    ) -> None:
        self.channel = channel
        self.interface = interface
        self.dt = dt
        self.host_id = host_id
        self.motors = {
            cid: EmulatedMotor(cid, model, position=(initial or {}).get(cid, 0.0))
            for cid, model in motors.items()
        }
        self.frames_received = 0
        self._bus: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def set_fault(self, can_id: int, fault: MotorFault | None) -> None:
        """Switch a fault on (or off with None) for one motor."""
        self.motors[can_id].fault = fault

    def start(self) -> EmulatedMitBus:
        """Connect to the channel and serve in a daemon thread."""
        import can

        self._bus = can.Bus(interface=self.interface, channel=self.channel)
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._serve, name=f"mit-emulator-{self.channel}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and disconnect; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    def __enter__(self) -> EmulatedMitBus:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _serve(self) -> None:
        import can

        while not self._stop.is_set():
            msg = self._bus.recv(timeout=0.05)
            if msg is None or msg.is_error_frame:
                continue
            motor = self.motors.get(msg.arbitration_id)
            if motor is None:
                continue
            self.frames_received += 1
            motor.step(bytes(msg.data), self.dt)
            if motor.fault is MotorFault.NO_REPLY:
                continue
            if motor.fault is MotorFault.ERROR_FRAME:
                out = can.Message(
                    arbitration_id=0x20000004,
                    is_error_frame=True,
                    is_extended_id=True,
                    data=bytes(8),
                )
            elif motor.fault is MotorFault.GARBAGE:
                out = can.Message(
                    arbitration_id=self.host_id, data=b"\xaa\x55\xaa", is_extended_id=False
                )
            else:
                data = bytearray(motor.reply())
                if motor.fault is MotorFault.WRONG_ID:
                    data[0] ^= 0x80
                out = can.Message(
                    arbitration_id=self.host_id, data=bytes(data), is_extended_id=False
                )
            self._bus.send(out)


def emulate_driver_buses(
    driver: Any, initial: dict[str, float] | None = None
) -> dict[str, EmulatedMitBus]:
    """Build (not start) one emulated bus per channel of a CanDriver, motors from its config.

    ``initial`` gives joint positions (rad, joint frame) the motors start at.
    """
    out: dict[str, EmulatedMitBus] = {}
    for ch in driver.channels:
        motors = {m.can_id: m.model for m in driver.motors if m.channel == ch}
        jm = driver.joint_map
        start = {
            m.can_id: float(jm.direction[m.index] * initial[m.joint] + jm.offset[m.index])
            for m in driver.motors
            if m.channel == ch and initial and m.joint in initial
        }
        out[ch] = EmulatedMitBus(
            driver.channel_map.get(ch, ch), motors, dt=driver.period, initial=start
        )
    return out
