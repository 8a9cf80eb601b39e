"""An emulated chain of Dynamixel X-series servos behind a pseudo-terminal (Protocol 2.0).

The driver opens the slave tty path like a U2D2 (``/dev/pts/N``); a thread serves the master fd:
ping, read, write, sync read and sync write with real CRC-16, one status packet per addressed
servo. Positions follow goals with first-order dynamics, stepped by ``dt`` per sync write of goal
positions (one per control tick), so runs are deterministic. Faults, per servo: corrupted CRC of
its replies, a silent (missing) servo, a servo answering with another id, and hardware error
bits (which also drop its torque, as a real servo does on overload).

As on X-series servos: a status packet's error byte carries the hardware-error alert bit (0x80)
while the Hardware Error Status register (70) is non-zero (bit 0 input voltage, 2 overheating,
3 motor encoder, 4 electrical shock, 5 overload); EEPROM (addresses below 64) is writable only
with torque off (access error otherwise); a Goal Position outside Min/Max Position Limit
(52/48) is refused with a data limit error (silently ignored in a sync write); a broadcast ping
is answered by every servo with its model number and firmware version.
"""

from __future__ import annotations

import math
import os
import select
import threading
import tty
from dataclasses import dataclass, field

from hal.drivers import dynamixel_protocol as dx


@dataclass
class EmulatedServo:
    """One servo: its control table and the dynamics of its position loop."""

    dxl_id: int
    time_constant: float = 0.03  # s
    table: bytearray = field(default_factory=lambda: bytearray(256))
    crc_fault: bool = False
    missing: bool = False
    answer_as: int | None = None  # a wrong id in its status packets
    firmware: int = 46

    def __post_init__(self) -> None:
        self.set_int(dx.MODEL_NUMBER, dx.XM430_W350_MODEL)
        self.set_int(dx.FIRMWARE_VERSION, self.firmware)
        self.set_int(dx.OPERATING_MODE, dx.POSITION_CONTROL_MODE)
        self.set_int(dx.RETURN_DELAY_TIME, 250)  # factory default
        self.set_int(dx.MAX_POSITION_LIMIT, dx.MAX_TICK)
        self.set_int(dx.MIN_POSITION_LIMIT, dx.MIN_TICK)
        self.set_int(dx.PRESENT_POSITION, dx.CENTER_TICK)
        self.set_int(dx.GOAL_POSITION, dx.CENTER_TICK)
        self.set_int(dx.PRESENT_INPUT_VOLTAGE, 120)
        self.set_int(dx.PRESENT_TEMPERATURE, 31)

    def get_int(self, reg: tuple[int, int]) -> int:
        """Unsigned value of a register."""
        addr, size = reg
        return int.from_bytes(self.table[addr : addr + size], "little")

    def set_int(self, reg: tuple[int, int], value: int) -> None:
        """Set a register (two's complement for negative values)."""
        addr, size = reg
        self.table[addr : addr + size] = (value % (1 << (8 * size))).to_bytes(size, "little")

    def write(self, addr: int, data: bytes) -> int:
        """A host write; returns the status error code (0: done, 6: data limit, 7: access).

        Torque cannot be enabled while a hardware error is latched (the write is ignored).
        """
        if addr < dx.EEPROM_END and self.torque_on:
            return 7
        if addr == dx.GOAL_POSITION[0] and len(data) == dx.GOAL_POSITION[1]:
            goal = dx.signed32(int.from_bytes(data, "little"))
            lo = dx.signed32(self.get_int(dx.MIN_POSITION_LIMIT))
            hi = dx.signed32(self.get_int(dx.MAX_POSITION_LIMIT))
            if not lo <= goal <= hi:
                return 6
        if addr == dx.TORQUE_ENABLE[0] and data[:1] == b"\x01" and self.hardware_error:
            return 0
        self.table[addr : addr + len(data)] = data
        return 0

    def read(self, addr: int, length: int) -> bytes:
        """A host read of ``length`` bytes from ``addr``."""
        return bytes(self.table[addr : addr + length])

    @property
    def hardware_error(self) -> int:
        """The Hardware Error Status register."""
        return self.table[dx.HARDWARE_ERROR_STATUS[0]]

    def set_hardware_error(self, bits: int) -> None:
        """Latch hardware error bits (0 clears); an error drops torque."""
        self.table[dx.HARDWARE_ERROR_STATUS[0]] = bits
        if bits:
            self.table[dx.TORQUE_ENABLE[0]] = 0

    @property
    def torque_on(self) -> bool:
        """Torque Enable register."""
        return self.table[dx.TORQUE_ENABLE[0]] == 1

    def step(self, dt: float) -> None:
        """Advance the position loop by ``dt``."""
        present = dx.signed32(self.get_int(dx.PRESENT_POSITION))
        if self.torque_on:
            goal = dx.signed32(self.get_int(dx.GOAL_POSITION))
            alpha = 1.0 - math.exp(-dt / self.time_constant)
            new = present + alpha * (goal - present)
            ticks = round(new)
            speed = (ticks - present) * (2.0 * math.pi / dx.TICKS_PER_REV) / dt
            self.set_int(dx.PRESENT_POSITION, ticks)
            self.set_int(dx.PRESENT_VELOCITY, round(speed / dx.VELOCITY_UNIT))
        else:
            self.set_int(dx.PRESENT_VELOCITY, 0)

    def status(self, params: bytes = b"", code: int = 0) -> bytes:
        """This servo's status packet (corrupted if the CRC fault is on)."""
        error = code | (dx.ALERT_BIT if self.hardware_error else 0)
        who = self.dxl_id if self.answer_as is None else self.answer_as
        packet = bytearray(dx.build_status(who, error, params))
        if self.crc_fault:
            packet[-1] ^= 0xFF
        return bytes(packet)


class EmulatedDynamixelChain:
    """Servos behind a pty; ``port`` is the tty path to give the driver. A context manager."""

    def __init__(
        self, ids: tuple[int, ...], *, dt: float = 0.005, initial: dict[int, float] | None = None
    ) -> None:
        self.dt = dt
        self.servos = {i: EmulatedServo(i) for i in ids}
        for i, rad in (initial or {}).items():
            self.servos[i].set_int(dx.PRESENT_POSITION, dx.rad_to_ticks(rad))
        self.parser = dx.PacketParser()
        self.packets_served = 0
        self._master: int | None = None
        self._slave: int | None = None
        self.port = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def fds(self) -> tuple[int, ...]:
        """The pty file descriptors held while running (for leak checks)."""
        return tuple(fd for fd in (self._master, self._slave) if fd is not None)

    def start(self) -> EmulatedDynamixelChain:
        """Create the pty pair and serve it from a daemon thread."""
        self._master, self._slave = os.openpty()
        # Raw mode: no echo, no line discipline; the slave fd stays open so the master never sees
        # EIO between a driver's close and its next open.
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._serve, args=(self._master,), name="dynamixel-emulator", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close both pty fds; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in self.fds:
            os.close(fd)
        self._master = self._slave = None

    def __enter__(self) -> EmulatedDynamixelChain:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _serve(self, master: int) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([master], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(master, 4096)
            except OSError:
                continue
            out = bytearray()
            for packet in self.parser.feed(data):
                self.packets_served += 1
                out += self._handle(packet)
            if out:
                os.write(master, bytes(out))

    def _handle(self, p: dx.Packet) -> bytes:
        if p.instruction == dx.SYNC_WRITE and p.dxl_id == dx.BROADCAST_ID:
            addr = int.from_bytes(p.params[0:2], "little")
            size = int.from_bytes(p.params[2:4], "little")
            body = p.params[4:]
            for k in range(0, len(body) - size + 1, size + 1):
                servo = self.servos.get(body[k])
                if servo is not None:
                    servo.write(addr, body[k + 1 : k + 1 + size])
            if addr == dx.GOAL_POSITION[0]:
                for servo in self.servos.values():
                    servo.step(self.dt)
            return b""
        if p.instruction == dx.SYNC_READ and p.dxl_id == dx.BROADCAST_ID:
            addr = int.from_bytes(p.params[0:2], "little")
            size = int.from_bytes(p.params[2:4], "little")
            out = bytearray()
            for i in p.params[4:]:
                servo = self.servos.get(i)
                if servo is not None and not servo.missing:
                    out += servo.status(servo.read(addr, size))
            return bytes(out)
        if p.instruction == dx.PING and p.dxl_id == dx.BROADCAST_ID:
            return b"".join(
                s.status(s.read(*dx.MODEL_NUMBER) + s.read(*dx.FIRMWARE_VERSION))
                for _, s in sorted(self.servos.items())
                if not s.missing
            )
        servo = self.servos.get(p.dxl_id)
        if servo is None or servo.missing:
            return b""
        if p.instruction == dx.PING:
            return servo.status(servo.read(*dx.MODEL_NUMBER) + servo.read(*dx.FIRMWARE_VERSION))
        if p.instruction == dx.READ:
            addr = int.from_bytes(p.params[0:2], "little")
            size = int.from_bytes(p.params[2:4], "little")
            return servo.status(servo.read(addr, size))
        if p.instruction == dx.WRITE:
            code = servo.write(int.from_bytes(p.params[0:2], "little"), p.params[2:])
            return servo.status(code=code)
        return dx.build_status(servo.dxl_id, 2)  # instruction error
