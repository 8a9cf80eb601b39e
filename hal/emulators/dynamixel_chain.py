"""An emulated chain of Dynamixel X-series servos behind a pseudo-terminal (Protocol 2.0).

The driver opens the slave tty path like a U2D2 (``/dev/pts/N``); a thread serves the master fd:
ping, read, write, sync read and sync write with real CRC-16, one status packet per addressed
servo. Positions follow goals with first-order dynamics, stepped by ``dt`` per sync write of goal
positions (one per control tick), so runs are deterministic. Faults, per servo: corrupted CRC of
its replies, a silent (missing) servo, and hardware error bits (which also drop its torque, as a
real servo does on overload).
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

    def __post_init__(self) -> None:
        self.write(dx.MODEL_NUMBER[0], dx.XM430_W350_MODEL.to_bytes(2, "little"))
        self.write(dx.OPERATING_MODE[0], bytes([dx.POSITION_CONTROL_MODE]))
        self.write(dx.RETURN_DELAY_TIME[0], bytes([250]))  # factory default
        self.set_int(dx.PRESENT_POSITION, dx.CENTER_TICK)
        self.set_int(dx.GOAL_POSITION, dx.CENTER_TICK)

    def get_int(self, reg: tuple[int, int]) -> int:
        """Unsigned value of a register."""
        addr, size = reg
        return int.from_bytes(self.table[addr : addr + size], "little")

    def set_int(self, reg: tuple[int, int], value: int) -> None:
        """Set a register (two's complement for negative values)."""
        addr, size = reg
        self.table[addr : addr + size] = (value % (1 << (8 * size))).to_bytes(size, "little")

    def write(self, addr: int, data: bytes) -> None:
        """A host write; torque cannot be enabled while a hardware error is latched."""
        if addr == dx.TORQUE_ENABLE[0] and data[:1] == b"\x01" and self.hardware_error:
            return
        self.table[addr : addr + len(data)] = data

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

    def status(self, params: bytes = b"") -> bytes:
        """This servo's status packet (corrupted if the CRC fault is on)."""
        error = dx.ALERT_BIT if self.hardware_error else 0
        packet = bytearray(dx.build_status(self.dxl_id, error, params))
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
        servo = self.servos.get(p.dxl_id)
        if servo is None or servo.missing:
            return b""
        if p.instruction == dx.PING:
            return servo.status(servo.read(0, 2) + b"\x2e")  # model number, firmware 46
        if p.instruction == dx.READ:
            addr = int.from_bytes(p.params[0:2], "little")
            size = int.from_bytes(p.params[2:4], "little")
            return servo.status(servo.read(addr, size))
        if p.instruction == dx.WRITE:
            servo.write(int.from_bytes(p.params[0:2], "little"), p.params[2:])
            return servo.status()
        return dx.build_status(servo.dxl_id, 2)  # instruction error
