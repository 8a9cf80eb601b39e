"""The ``dynamixel`` driver: X-series servos on Protocol 2.0 through ROBOTIS ``dynamixel_sdk``.

Each tick: one GroupSyncWrite of goal positions, one sync read of present velocity+position whose
status packets are collected servo by servo, so a timeout, a corrupt packet or a hardware error
alert names its joint. Servo ids are robot.yaml's servo ids; port, baud rate and the adapter's
latency timer come from the ``dynamixel`` section of buses.yaml. ``dynamixel_sdk`` is imported
when the port is opened.
"""

from __future__ import annotations

import select
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.config import bounded, load_file
from hal.driver import Driver
from hal.drivers import dynamixel_protocol as dx
from hal.drivers.joint_map import JointMap, buses_file
from hal.errors import (
    ConfigError,
    DriverIOError,
    DriverTimeoutError,
    HalError,
    ServoFaultError,
)
from hal.robot import RobotDescription
from hal.types import JointState

# X-series rates that dynamixel_sdk's PortHandler accepts (it refuses 4.5 Mbaud).
BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
COMM_SUCCESS = 0
COMM_RX_TIMEOUT = -3001
COMM_RX_CORRUPT = -3002
READ_START = dx.PRESENT_VELOCITY[0]  # velocity (128..131) and position (132..135) in one read
READ_LENGTH = 8


@dataclass(frozen=True)
class DynamixelConfig:
    """The ``dynamixel`` section of buses.yaml."""

    port: str = "/dev/ttyUSB0"
    baudrate: int = bounded(4_000_000, 9600, 4_000_000)
    latency_timer_ms: float = bounded(16.0, 0.0, 16.0)


def load_dynamixel_config(
    robot: RobotDescription, path: str | Path | None = None
) -> DynamixelConfig:
    """Load the ``dynamixel`` section; the baud rate must be one the X series supports."""
    source = Path(path) if path is not None else buses_file(robot)
    cfg = load_file(source, DynamixelConfig, "dynamixel")
    if cfg.baudrate not in BAUD_RATES:
        raise ConfigError(
            str(source),
            "dynamixel.baudrate",
            f"{cfg.baudrate} is not an X-series baud rate; allowed {BAUD_RATES}",
        )
    return cfg


def _port_class() -> type:
    from dynamixel_sdk import PortHandler

    class WaitingPortHandler(PortHandler):
        """PortHandler that sleeps in select() instead of spinning, with a configurable latency.

        The stock handler polls the port with zero-timeout reads until the reply timeout, which
        burns a core on the onboard computer (and, with an emulator thread in the same process,
        starves it of the GIL). Its timeout assumes the FTDI default latency of 16 ms; with the
        U2D2's latency timer set to 1 ms a missing servo is detected in ~4 ms instead of ~34 ms.
        """

        latency_ms: float = 16.0

        def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (SDK name)
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = (
                self.tx_time_per_byte * packet_length + self.latency_ms * 2.0 + 2.0
            )

        def readPort(self, length: int) -> bytes:  # noqa: N802 (SDK name)
            if self.ser.in_waiting == 0:
                left_ms = self.packet_timeout - self.getTimeSinceStart()
                if left_ms > 0:
                    select.select([self.ser.fileno()], [], [], left_ms / 1000.0)
            return self.ser.read(length)

    return WaitingPortHandler


class DynamixelDriver(Driver):
    """X-series servos on one Protocol 2.0 port (U2D2 or any USB-RS485/TTL adapter)."""

    name = "dynamixel"

    def __init__(
        self,
        robot: RobotDescription | str = "salamander",
        period: float = 0.005,
        config: DynamixelConfig | str | Path | None = None,
        calibration: Mapping[str, Any] | None = None,
        port: str | None = None,
        baudrate: int | None = None,
        **kw: Any,
    ) -> None:
        super().__init__(robot, period, **kw)
        cfg = (
            config
            if isinstance(config, DynamixelConfig)
            else load_dynamixel_config(self.robot, config)
        )
        self.config = cfg
        self.port_name = port or cfg.port
        self.baudrate = baudrate or cfg.baudrate
        self.joint_map = JointMap(self.joint_names, calibration)
        self.ids = self.robot.servo_ids
        self._port: Any = None
        self._ph: Any = None

    # --- hooks -----------------------------------------------------------------------------
    def _open(self) -> None:
        from dynamixel_sdk import PacketHandler

        port = _port_class()(self.port_name)
        port.latency_ms = self.config.latency_timer_ms
        try:
            opened = port.openPort() and port.setBaudRate(self.baudrate)
        except OSError as exc:  # pyserial's SerialException is an OSError
            raise DriverIOError(
                f"dynamixel driver: cannot open {self.port_name!r} at {self.baudrate} baud: {exc}; "
                "check the U2D2 is plugged in and you are in the dialout group"
            ) from exc
        if not opened:
            raise DriverIOError(
                f"dynamixel driver: {self.port_name!r} refused baud rate "
                f"{self.baudrate}; use one of {BAUD_RATES}"
            )
        self._port, self._ph = port, PacketHandler(2.0)
        try:
            for i, dxl_id in enumerate(self.ids):
                _model, result, error = self._ph.ping(self._port, dxl_id)
                self._check(i, result, error, "ping")
            self._sync_write(dx.TORQUE_ENABLE, [0] * len(self.ids))
            # EEPROM registers: written only when wrong, and only with torque off. The factory
            # return delay (500 us per reply) alone would take 9.5 ms of a 5 ms tick.
            self._ensure(dx.OPERATING_MODE, dx.POSITION_CONTROL_MODE, "position control mode")
            self._ensure(dx.RETURN_DELAY_TIME, 0, "return delay time 0")
        except Exception:
            self._close()
            raise

    def _enable(self) -> None:
        present = self._read().position
        # Goal = present before torque on, so the servos do not jump to a stale goal.
        self._write(present)
        self._sync_write(dx.TORQUE_ENABLE, [1] * len(self.ids))
        try:
            # A servo with a latched hardware error ignores torque enable: confirm each is on.
            for i, raw in enumerate(self._sync_read(*dx.TORQUE_ENABLE, "confirm torque on")):
                if raw[0] != 1:
                    raise ServoFaultError(
                        self.joint_names[i],
                        f"Dynamixel id {self.ids[i]} did not turn torque on; "
                        "check its hardware error status",
                    )
        except HalError:
            # The base class only drops torque for faults once ENABLED; enable() is not there yet.
            self._disable()
            raise

    def _disable(self) -> None:
        if self._port is not None:
            self._sync_write(dx.TORQUE_ENABLE, [0] * len(self.ids))

    def _close(self) -> None:
        port, self._port = self._port, None
        if port is not None and port.is_open:
            port.closePort()

    def _write(self, targets: np.ndarray) -> None:
        motor = self.joint_map.to_motor(targets)
        ticks = [min(max(dx.rad_to_ticks(float(r)), 0), dx.TICKS_PER_REV - 1) for r in motor]
        self._sync_write(dx.GOAL_POSITION, ticks)

    def _read(self) -> JointState:
        raw = self._sync_read(READ_START, READ_LENGTH, "sync read")
        velocity = np.array([dx.signed32(int.from_bytes(r[0:4], "little")) for r in raw])
        ticks = [dx.signed32(int.from_bytes(r[4:8], "little")) for r in raw]
        position = np.array([dx.ticks_to_rad(t) for t in ticks])
        return JointState(
            t=time.monotonic(),
            position=self.joint_map.to_joint(position),
            velocity=self.joint_map.velocity_to_joint(velocity * dx.VELOCITY_UNIT),
        )

    # --- helpers ---------------------------------------------------------------------------
    def _sync_read(self, addr: int, length: int, what: str) -> list[bytes]:
        """One sync read; status packets are taken servo by servo so a failure names its joint."""
        from dynamixel_sdk import GroupSyncRead

        group = GroupSyncRead(self._port, self._ph, addr, length)
        for dxl_id in self.ids:
            group.addParam(dxl_id)
        result = group.txPacket()
        if result != COMM_SUCCESS:
            raise DriverIOError(
                f"dynamixel driver: {what} not sent on {self.port_name}: "
                f"{self._ph.getTxRxResult(result)}; check the adapter"
            )
        out = []
        for i, dxl_id in enumerate(self.ids):
            data, result, error = self._ph.readRx(self._port, dxl_id, length)
            self._check(i, result, error, what)
            out.append(bytes(data))
        return out

    def _sync_write(self, reg: tuple[int, int], values: list[int]) -> None:
        from dynamixel_sdk import GroupSyncWrite

        addr, size = reg
        group = GroupSyncWrite(self._port, self._ph, addr, size)
        for dxl_id, value in zip(self.ids, values, strict=True):
            group.addParam(dxl_id, list(int(value).to_bytes(size, "little")))
        result = group.txPacket()
        if result != COMM_SUCCESS:
            raise DriverIOError(
                f"dynamixel driver: sync write to address {addr} failed on "
                f"{self.port_name}: {self._ph.getTxRxResult(result)}"
            )

    def _ensure(self, reg: tuple[int, int], value: int, what: str) -> None:
        for i, dxl_id in enumerate(self.ids):
            present, result, error = self._ph.read1ByteTxRx(self._port, dxl_id, reg[0])
            self._check(i, result, error, f"read {what}")
            if present != value:
                result, error = self._ph.write1ByteTxRx(self._port, dxl_id, reg[0], value)
                self._check(i, result, error, f"set {what}")

    def _check(self, index: int, result: int, error: int, what: str) -> None:
        joint = self.joint_names[index]
        where = f"joint {joint!r} (Dynamixel id {self.ids[index]} on {self.port_name})"
        if result == COMM_RX_TIMEOUT:
            raise DriverTimeoutError(
                f"dynamixel driver: {what}: no reply from {where}; "
                "check its power, id, baud rate and the daisy chain"
            )
        if result == COMM_RX_CORRUPT:
            raise DriverIOError(
                f"dynamixel driver: {what}: corrupt reply (bad CRC or length) "
                f"from {where}; check cabling, termination and baud rate"
            )
        if result != COMM_SUCCESS:
            raise DriverIOError(
                f"dynamixel driver: {what}: {self._ph.getTxRxResult(result)} for {where}"
            )
        if error & dx.ALERT_BIT:
            bits, res, _ = self._ph.read1ByteTxRx(
                self._port, self.ids[index], dx.HARDWARE_ERROR_STATUS[0]
            )
            detail = (
                dx.describe_hardware_error(bits)
                if res == COMM_SUCCESS
                else "hardware error status unreadable"
            )
            raise ServoFaultError(
                joint,
                f"Dynamixel id {self.ids[index]} reports {detail}; "
                "remove the cause, then reboot the servo to clear it",
            )
        if error & 0x7F:
            raise DriverIOError(
                f"dynamixel driver: {what}: {where} answered {dx.describe_status_error(error)}"
            )
