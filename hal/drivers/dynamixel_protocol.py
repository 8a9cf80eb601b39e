"""Dynamixel Protocol 2.0, pure: CRC-16, packets with byte stuffing, X-series control table, units.

Packet: ``FF FF FD 00 | id | length (LE16) | instruction | params | CRC16 (LE)``, where length
counts instruction, params and CRC. Status packets use instruction 0x55 and start their params
with an error byte. Inside instruction and params, ``FF FF FD`` is stuffed to ``FF FF FD FD``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE

# Instructions
PING = 0x01
READ = 0x02
WRITE = 0x03
SYNC_READ = 0x82
SYNC_WRITE = 0x83
STATUS = 0x55

# X-series (XM430, XL430, ...) control table: address, size
MODEL_NUMBER = (0, 2)
FIRMWARE_VERSION = (6, 1)
RETURN_DELAY_TIME = (9, 1)  # unit 2 us; factory default 250 (500 us per reply)
OPERATING_MODE = (11, 1)
MAX_POSITION_LIMIT = (48, 4)  # EEPROM, ticks; bounds Goal Position in position control mode
MIN_POSITION_LIMIT = (52, 4)
TORQUE_ENABLE = (64, 1)
HARDWARE_ERROR_STATUS = (70, 1)
GOAL_POSITION = (116, 4)
PRESENT_VELOCITY = (128, 4)
PRESENT_POSITION = (132, 4)
PRESENT_INPUT_VOLTAGE = (144, 2)  # 0.1 V
PRESENT_TEMPERATURE = (146, 1)  # degrees C
EEPROM_END = 64  # addresses below Torque Enable are EEPROM: writable only with torque off
POSITION_CONTROL_MODE = 3
XM430_W350_MODEL = 1020

TICKS_PER_REV = 4096
CENTER_TICK = 2048  # 0 rad
MIN_TICK = 0  # position control mode range
MAX_TICK = TICKS_PER_REV - 1
VELOCITY_UNIT = 0.229 * 2.0 * math.pi / 60.0  # rad/s per LSB (0.229 rev/min)

ALERT_BIT = 0x80  # in the status error byte: the servo's hardware error status is non-zero
STATUS_ERRORS = {
    1: "result fail",
    2: "instruction error",
    3: "CRC error",
    4: "data range error",
    5: "data length error",
    6: "data limit error",
    7: "access error",
}
HARDWARE_ERRORS = {
    0: "input voltage error",
    2: "overheating",
    3: "motor encoder error",
    4: "electrical shock",
    5: "overload",
}


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16 (polynomial 0x8005, initial 0, not reflected) as Protocol 2.0 uses it."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert an extra 0xFD after every ``FF FF FD`` in instruction+params."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the stuffing inserted by :func:`stuff`."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if (
            body[i] == 0xFD
            and len(out) >= 3
            and out[-3] == 0xFF
            and out[-2] == 0xFF
            and i + 1 < len(body)
            and body[i + 1] == 0xFD
        ):
            i += 1
        i += 1
    return bytes(out)


def build_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete packet with stuffing and CRC."""
    body = stuff(bytes([instruction]) + params)
    head = HEADER + bytes([dxl_id]) + (len(body) + 2).to_bytes(2, "little")
    packet = head + body
    return packet + crc16(packet).to_bytes(2, "little")


def build_status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet (the servo's answer)."""
    return build_packet(dxl_id, STATUS, bytes([error]) + params)


@dataclass(frozen=True)
class Packet:
    """A parsed packet: id, instruction and unstuffed params (status: params[0] is the error)."""

    dxl_id: int
    instruction: int
    params: bytes


class PacketParser:
    """Incremental parser of a byte stream; packets with a bad CRC are dropped and counted."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_errors = 0

    def feed(self, data: bytes) -> list[Packet]:
        """Add received bytes; return the complete packets found so far."""
        self._buf += data
        out: list[Packet] = []
        while True:
            start = self._buf.find(HEADER)
            if start < 0:
                # Keep a possible partial header at the end.
                del self._buf[: max(0, len(self._buf) - 3)]
                return out
            del self._buf[:start]
            if len(self._buf) < 7:
                return out
            length = int.from_bytes(self._buf[5:7], "little")
            total = 7 + length
            if length < 3:
                del self._buf[:4]
                continue
            if len(self._buf) < total:
                return out
            packet = bytes(self._buf[:total])
            del self._buf[:total]
            if crc16(packet[:-2]) != int.from_bytes(packet[-2:], "little"):
                self.crc_errors += 1
                continue
            body = unstuff(packet[7:-2])
            out.append(Packet(packet[4], body[0], body[1:]))


def ticks_to_rad(ticks: int) -> float:
    """Present/goal position ticks (4096 per turn, 2048 = 0 rad) to radians."""
    return (ticks - CENTER_TICK) * 2.0 * math.pi / TICKS_PER_REV


def rad_to_ticks(rad: float) -> int:
    """Radians to position ticks, rounded to the nearest tick."""
    return round(rad * TICKS_PER_REV / (2.0 * math.pi)) + CENTER_TICK


def rad_to_ticks_exact(rad: float) -> float:
    """Radians to position ticks, unrounded (to report how far out of range a value is)."""
    return rad * TICKS_PER_REV / (2.0 * math.pi) + CENTER_TICK


def signed32(value: int) -> int:
    """Interpret an unsigned 32-bit register value as signed."""
    return value - (1 << 32) if value & 0x80000000 else value


def describe_status_error(error: int) -> str:
    """Human text for a status packet's error byte."""
    parts = []
    code = error & 0x7F
    if code:
        parts.append(STATUS_ERRORS.get(code, f"unknown error {code}"))
    if error & ALERT_BIT:
        parts.append("hardware error alert")
    return ", ".join(parts) or "no error"


def describe_hardware_error(bits: int) -> str:
    """Human text for the Hardware Error Status register (address 70)."""
    names = [text for bit, text in HARDWARE_ERRORS.items() if bits & (1 << bit)]
    return ", ".join(names) or f"unknown hardware error bits 0x{bits:02X}"


def tick_wire_bytes(n_servos: int, read_length: int) -> int:
    """Bytes on the wire per tick: one sync write of 4-byte goals, one sync read, n status packets.

    Sync write: 14 + 5n; sync read instruction: 14 + n; each status: 11 + read_length.
    """
    return (14 + 5 * n_servos) + (14 + n_servos) + n_servos * (11 + read_length)


def tick_wire_time(
    n_servos: int, read_length: int, baudrate: int, return_delay_s: float = 0.0
) -> float:
    """Seconds per tick on the wire (10 bits per byte) plus each servo's return delay."""
    return tick_wire_bytes(n_servos, read_length) * 10.0 / baudrate + n_servos * return_delay_s
