"""The ``dynamixel`` driver: X-series servos on Protocol 2.0 through ROBOTIS ``dynamixel_sdk``.

Each tick: one GroupSyncWrite of goal positions, one sync read of present velocity+position whose
status packets are collected servo by servo, so a timeout, a corrupt packet or a hardware error
alert names its joint; a status packet from another id than the one waited for is an error
naming both. Servo ids are robot.yaml's servo ids; port, baud rate and the adapter's latency
timer come from the ``dynamixel`` section of buses.yaml. ``dynamixel_sdk`` is imported when the
port is opened.

Servo-side limits: the calibrated joint limits, mapped through the calibration, must fit the
position-mode range (ticks 0..4095), or construction fails naming the joint and the numbers. At
open the driver writes them as Min/Max Position Limit and reads them back, so the servos refuse
goals outside the limits even if the host misbehaves. A joint resting outside its limits at
enable gets its servo-side range widened to include where it rests (torque is still off then),
so the host's rate-limited ramp can bring it inside; the next open or enable narrows it again.
"""

from __future__ import annotations

import logging
import math
import select
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.bus_stats import BusCounters
from hal.driver import Driver
from hal.drivers import dynamixel_protocol as dx
from hal.drivers.joint_map import JointMap, buses_file
from hal.errors import (
    DriverIOError,
    DriverTimeoutError,
    HalError,
    LifecycleError,
    ServoFaultError,
    TargetError,
)
from hal.robot import RobotDescription
from hal.types import BusStats, DriverState, JointState, ServoInfo
from typedconfig import ConfigError, bounded, load_file

log = logging.getLogger(__name__)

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


def servo_limit_ticks(
    robot: RobotDescription, joint_map: JointMap, source: str
) -> list[tuple[int, int]]:
    """(min, max) Goal Position ticks per servo from the calibrated joint limits.

    Rounded outwards so the joint limits themselves stay reachable. Raises ConfigError naming the
    joint and the numbers when the calibration puts a limit outside ticks 0..4095, where the
    servo would saturate silently.
    """
    lo, hi = joint_map.motor_range(robot.lower, robot.upper)
    out = []
    for i, name in enumerate(robot.joint_names):
        t_lo, t_hi = dx.rad_to_ticks_exact(float(lo[i])), dx.rad_to_ticks_exact(float(hi[i]))
        if t_lo < dx.MIN_TICK - 1e-6 or t_hi > dx.MAX_TICK + 1e-6:
            raise ConfigError(
                source,
                f"calibration of {name}",
                f"direction {joint_map.direction[i]:+.0f}, offset {joint_map.offset[i]:.4g} rad "
                f"and limits [{robot.lower[i]:.4g}, {robot.upper[i]:.4g}] rad put the servo "
                f"(Dynamixel id {robot.servo_ids[i]}) at ticks {t_lo:.1f}..{t_hi:.1f} "
                f"({lo[i]:.4g}..{hi[i]:.4g} rad), outside its position range "
                f"{dx.MIN_TICK}..{dx.MAX_TICK} ({dx.ticks_to_rad(dx.MIN_TICK):.4g}.."
                f"{dx.ticks_to_rad(dx.MAX_TICK):.4g} rad); re-mount the horn or recalibrate",
            )
        out.append(
            (max(dx.MIN_TICK, math.floor(t_lo + 1e-9)), min(dx.MAX_TICK, math.ceil(t_hi - 1e-9)))
        )
    return out


def _handler_class() -> type:
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

    class RecordingPacketHandler(Protocol2PacketHandler):
        """Protocol 2.0 handler that remembers the ids of the status packets it received.

        The SDK skips a status packet whose id is not the awaited one and then reports a plain
        timeout; the recorded ids let the driver say which servo answered instead.
        """

        def __init__(self) -> None:
            super().__init__()
            self.received_ids: list[int] = []

        def rxPacket(self, port: Any, fast_option: bool) -> Any:  # noqa: N802 (SDK name)
            rxpacket, result = super().rxPacket(port, fast_option)
            if result == COMM_SUCCESS:
                self.received_ids.append(int(rxpacket[4]))
            return rxpacket, result

    return RecordingPacketHandler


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
    partial_torque = True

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
        source = str(config) if isinstance(config, str | Path) else str(buses_file(self.robot))
        self.limit_ticks = servo_limit_ticks(self.robot, self.joint_map, source)
        self.ids = self.robot.servo_ids
        self._port: Any = None
        self._ph: Any = None
        self._counters = BusCounters(self.port_name)

    # --- hooks -----------------------------------------------------------------------------
    def _open(self) -> None:
        self._open_port()
        try:
            for i, dxl_id in enumerate(self.ids):
                _model, result, error = self._ph.ping(self._port, dxl_id)
                self._check(i, result, error, "ping")
            self._sync_write(dx.TORQUE_ENABLE, [0] * len(self.ids))
            # EEPROM registers: written only when wrong, and only with torque off. The factory
            # return delay (500 us per reply) alone would take 9.5 ms of a 5 ms tick.
            self._ensure(dx.OPERATING_MODE, dx.POSITION_CONTROL_MODE, "position control mode")
            self._ensure(dx.RETURN_DELAY_TIME, 0, "return delay time 0")
            self._write_limits(self.limit_ticks)
        except Exception:
            self._close()
            raise

    def scan(self) -> list[ServoInfo]:
        """Broadcast ping, then read position, input voltage and temperature of each servo found.

        Needs the driver closed: it opens the port alone, so missing servos are found rather
        than fatal. Touches no register but reads.
        """
        if self.state is not DriverState.CLOSED:
            raise LifecycleError(
                f"dynamixel driver: scan() needs state closed, it is {self.state.value}"
            )
        self._open_port()
        try:
            answers, result = self._ph.broadcastPing(self._port)
            if result not in (COMM_SUCCESS, COMM_RX_TIMEOUT):
                raise DriverIOError(
                    f"dynamixel driver: broadcast ping on {self.port_name}: "
                    f"{self._ph.getTxRxResult(result)}; check cabling and baud rate"
                )
            found = []
            for dxl_id, (model, firmware) in sorted(answers.items()):
                values = []
                for reg in (dx.PRESENT_POSITION, dx.PRESENT_INPUT_VOLTAGE, dx.PRESENT_TEMPERATURE):
                    data, res, _err = self._ph.readTxRx(self._port, dxl_id, *reg)
                    values.append(int.from_bytes(bytes(data), "little") if res == 0 else None)
                ticks, decivolts, celsius = values
                found.append(
                    ServoInfo(
                        dxl_id,
                        self.port_name,
                        model_number=int(model),
                        firmware=int(firmware),
                        position=None if ticks is None else dx.ticks_to_rad(dx.signed32(ticks)),
                        voltage=None if decivolts is None else decivolts / 10.0,
                        temperature=None if celsius is None else float(celsius),
                    )
                )
            return found
        finally:
            self._close()

    def _open_port(self) -> None:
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
        self._port, self._ph = port, _handler_class()()
        self._counters = BusCounters(self.port_name)

    def _enable(self) -> None:
        present = self._read().position
        ticks = self._ticks(present)
        # A servo refuses goals outside its limits: widen them to where the joint rests, or the
        # first goal it accepts would be the limit itself, a jump.
        limits = [
            (min(lo, t), max(hi, t)) for (lo, hi), t in zip(self.limit_ticks, ticks, strict=True)
        ]
        for i, (wide, cal) in enumerate(zip(limits, self.limit_ticks, strict=True)):
            if wide != cal:
                log.warning(
                    "dynamixel driver: joint %r rests at tick %d, outside its limits %d..%d; "
                    "servo-side range widened until it is brought inside",
                    self.joint_names[i],
                    ticks[i],
                    *cal,
                )
        self._write_limits(limits)
        # Goal = present before torque on, so the servos do not jump to a stale goal.
        self._sync_write(dx.GOAL_POSITION, ticks)
        on = [int(m) for m in self.torque_mask]
        self._sync_write(dx.TORQUE_ENABLE, on)
        try:
            # A servo with a latched hardware error ignores torque enable: confirm each is on.
            for i, raw in enumerate(self._sync_read(*dx.TORQUE_ENABLE, "confirm torque on")):
                if raw[0] != on[i]:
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
        self._sync_write(dx.GOAL_POSITION, self._ticks(targets))

    def bus_stats(self) -> dict[str, BusStats]:
        """The serial bus: instructions sent, status packets, latency, timeouts, stray, errors."""
        return {self.port_name: self._counters.snapshot()}

    def read_register(self, joint: str, reg: tuple[int, int]) -> int:
        """Read one register (address, size) of a joint's servo (bring-up tools, tests)."""
        i = self.robot.index(joint)
        self._ph.received_ids.clear()
        data, result, error = self._ph.readTxRx(self._port, self.ids[i], reg[0], reg[1])
        self._check(i, result, error, f"read address {reg[0]}")
        return int.from_bytes(bytes(data), "little")

    def _ticks(self, joint_positions: np.ndarray) -> list[int]:
        motor = self.joint_map.to_motor(joint_positions)
        ticks = [dx.rad_to_ticks(float(r)) for r in motor]
        for i, t in enumerate(ticks):
            if not dx.MIN_TICK <= t <= dx.MAX_TICK:
                # The range check at construction keeps clamped targets inside: never saturate.
                raise TargetError(
                    f"dynamixel driver: joint {self.joint_names[i]!r} target "
                    f"{float(joint_positions[i]):.4g} rad is servo tick {t}, outside "
                    f"{dx.MIN_TICK}..{dx.MAX_TICK}; nothing sent"
                )
        return ticks

    def _write_limits(self, limits: list[tuple[int, int]]) -> None:
        """Set Min/Max Position Limit where they differ, then read every one back."""
        for i, (lo, hi) in enumerate(limits):
            for reg, value, what in (
                (dx.MIN_POSITION_LIMIT, lo, "Min Position Limit"),
                (dx.MAX_POSITION_LIMIT, hi, "Max Position Limit"),
            ):
                present = self._read4(i, reg, f"read {what}")
                if present != value:
                    self._ph.received_ids.clear()
                    result, error = self._ph.write4ByteTxRx(self._port, self.ids[i], reg[0], value)
                    self._check(i, result, error, f"set {what} {value}")
                    back = self._read4(i, reg, f"read back {what}")
                    if back != value:
                        raise DriverIOError(
                            f"dynamixel driver: joint {self.joint_names[i]!r} (Dynamixel id "
                            f"{self.ids[i]}): wrote {what} {value}, read back {back}; "
                            "the servo keeps other limits, check that torque is off and the "
                            "EEPROM is not locked"
                        )

    def _read4(self, index: int, reg: tuple[int, int], what: str) -> int:
        self._ph.received_ids.clear()
        value, result, error = self._ph.read4ByteTxRx(self._port, self.ids[index], reg[0])
        self._check(index, result, error, what)
        return int(value)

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
        self._ph.received_ids.clear()
        result = group.txPacket()
        self._counters.tx += 1
        if result != COMM_SUCCESS:
            raise DriverIOError(
                f"dynamixel driver: {what} not sent on {self.port_name}: "
                f"{self._ph.getTxRxResult(result)}; check the adapter"
            )
        out = []
        sent = time.perf_counter()
        for i, dxl_id in enumerate(self.ids):
            self._ph.received_ids.clear()
            data, result, error = self._ph.readRx(self._port, dxl_id, length)
            self._check(i, result, error, what, group=True)
            self._counters.reply(time.perf_counter() - sent)
            out.append(bytes(data))
        return out

    def _sync_write(self, reg: tuple[int, int], values: list[int]) -> None:
        from dynamixel_sdk import GroupSyncWrite

        addr, size = reg
        group = GroupSyncWrite(self._port, self._ph, addr, size)
        for dxl_id, value in zip(self.ids, values, strict=True):
            group.addParam(dxl_id, list(int(value).to_bytes(size, "little")))
        result = group.txPacket()
        self._counters.tx += 1
        if result != COMM_SUCCESS:
            self._counters.last_error = f"sync write to address {addr} failed"
            raise DriverIOError(
                f"dynamixel driver: sync write to address {addr} failed on "
                f"{self.port_name}: {self._ph.getTxRxResult(result)}"
            )

    def _ensure(self, reg: tuple[int, int], value: int, what: str) -> None:
        for i, dxl_id in enumerate(self.ids):
            self._ph.received_ids.clear()
            present, result, error = self._ph.read1ByteTxRx(self._port, dxl_id, reg[0])
            self._check(i, result, error, f"read {what}")
            if present != value:
                self._ph.received_ids.clear()
                result, error = self._ph.write1ByteTxRx(self._port, dxl_id, reg[0], value)
                self._check(i, result, error, f"set {what}")

    def _check(self, index: int, result: int, error: int, what: str, group: bool = False) -> None:
        try:
            self._check_reply(index, result, error, what, group)
        except HalError as exc:
            self._counters.last_error = str(exc)
            raise
        finally:
            self._ph.received_ids.clear()

    def _check_reply(self, index: int, result: int, error: int, what: str, group: bool) -> None:
        joint = self.joint_names[index]
        where = f"joint {joint!r} (Dynamixel id {self.ids[index]} on {self.port_name})"
        # In a sync read the next servos' packets may come while one is missing: those ids are
        # expected, and the missing one is a timeout. Any other id answered in its place.
        others = [
            i
            for i in self._ph.received_ids
            if i != self.ids[index] and not (group and i in self.ids)
        ]
        if result != COMM_SUCCESS and others:
            self._counters.stray += len(others)
            known = {sid: n for sid, n in zip(self.ids, self.joint_names, strict=True)}
            who = ", ".join(
                f"id {i}" + (f" (joint {known[i]!r})" if i in known else " (not in robot.yaml)")
                for i in dict.fromkeys(others)
            )
            raise DriverIOError(
                f"dynamixel driver: {what}: waited for {where}, but the status packet came "
                f"from {who}; two servos may share an id, or a servo has the wrong id "
                "(check with salamander scan --driver dynamixel)"
            )
        if result == COMM_RX_TIMEOUT:
            self._counters.timeouts += 1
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
