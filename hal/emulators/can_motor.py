"""Emulated MIT-mode motor nodes on a python-can bus (the motor side of hal/drivers/can.py).

One :class:`EmulatedMitBus` serves every motor on one channel from a thread. python-can's
``virtual`` interface only connects buses of one process, so the emulator runs in the test's
process. Motor dynamics are first order, stepped by a fixed ``dt`` per command, so runs are
deterministic. Faults are switched per motor with :meth:`EmulatedMitBus.set_fault`.

As MIT-mode firmware does, a motor answers every frame on its own CAN id with a 6-byte reply on
the host's CAN id (``host_id``, default 0) whose first byte is the motor id. Other nodes and the
controller's own error reports are modelled with :meth:`EmulatedMitBus.send_foreign` and
:meth:`EmulatedMitBus.send_error_frame` (error frames as SocketCAN delivers them: the class bits
of ``linux/can/error.h`` in the id, details in the data).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from enum import Enum
from typing import Any

from hal.drivers.can_errors import (
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_RX_PASSIVE,
    CAN_ERR_CRTL_TX_PASSIVE,
    error_frame_fields,
)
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
    ERROR_FRAME = "error_frame"  # no reply; the controller reports error-passive instead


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
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def set_fault(self, can_id: int, fault: MotorFault | None) -> None:
        """Switch a fault on (or off with None) for one motor."""
        self.motors[can_id].fault = fault

    def send_foreign(self, arbitration_id: int, data: bytes, extended: bool = False) -> None:
        """Put a frame of another node on the bus (traffic the driver must not take as a reply)."""
        import can

        self._send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended))

    def send_error_frame(
        self, classes: int, controller: int = 0, tx_errors: int = 0, rx_errors: int = 0
    ) -> None:
        """Report a bus error the way SocketCAN does (classes: ``CAN_ERR_*`` bits)."""
        import can

        can_id, data = error_frame_fields(classes, controller, tx_errors, rx_errors)
        self._send(
            can.Message(arbitration_id=can_id, is_error_frame=True, is_extended_id=True, data=data)
        )

    def _send(self, msg: object) -> None:
        if self._bus is None:
            raise RuntimeError("emulated bus not started; call start() first")
        with self._send_lock:
            self._bus.send(msg)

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
                can_id, data = error_frame_fields(
                    CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE, 128, 128
                )
                out = can.Message(
                    arbitration_id=can_id, is_error_frame=True, is_extended_id=True, data=data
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
            with self._send_lock:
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
            driver.channel_map.get(ch, ch),
            motors,
            dt=driver.period,
            host_id=driver.reply_ids[ch],
            initial=start,
        )
    return out
