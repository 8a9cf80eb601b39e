"""Linux input events (``struct input_event``) read straight from /dev/input/eventN.

On 64-bit Linux an event is 24 bytes: ``struct timeval`` (two native longs: seconds,
microseconds), then ``__u16 type``, ``__u16 code``, ``__s32 value``. The ``evdev`` package is
not needed (it may have to be compiled). The event codes below are those of
``linux/input-event-codes.h`` that a standard gamepad reports.

A regular file of such records (a capture) is replayed at its recorded pace, so the same code
path is tested without a device (there is no /dev/uinput on test machines).
"""

from __future__ import annotations

import fcntl
import glob
import os
import select
import stat
import struct
import time
from dataclasses import dataclass

EVENT = struct.Struct("@llHHi")
EV_SYN, EV_KEY, EV_ABS = 0x00, 0x01, 0x03
ABSINFO = struct.Struct("@6i")  # value, minimum, maximum, fuzz, flat, resolution

ABS_CODES = {
    "ABS_X": 0x00, "ABS_Y": 0x01, "ABS_Z": 0x02, "ABS_RX": 0x03, "ABS_RY": 0x04, "ABS_RZ": 0x05,
    "ABS_THROTTLE": 0x06, "ABS_RUDDER": 0x07, "ABS_GAS": 0x09, "ABS_BRAKE": 0x0A,
    "ABS_HAT0X": 0x10, "ABS_HAT0Y": 0x11,
}  # fmt: skip
KEY_CODES = {
    "BTN_SOUTH": 0x130, "BTN_A": 0x130, "BTN_EAST": 0x131, "BTN_B": 0x131, "BTN_C": 0x132,
    "BTN_NORTH": 0x133, "BTN_X": 0x133, "BTN_WEST": 0x134, "BTN_Y": 0x134, "BTN_Z": 0x135,
    "BTN_TL": 0x136, "BTN_TR": 0x137, "BTN_TL2": 0x138, "BTN_TR2": 0x139,
    "BTN_SELECT": 0x13A, "BTN_START": 0x13B, "BTN_MODE": 0x13C,
    "BTN_THUMBL": 0x13D, "BTN_THUMBR": 0x13E,
    "BTN_TRIGGER": 0x120, "BTN_THUMB": 0x121, "BTN_THUMB2": 0x122, "BTN_TOP": 0x123,
    "BTN_TOP2": 0x124, "BTN_PINKIE": 0x125, "BTN_BASE": 0x126, "BTN_BASE2": 0x127,
}  # fmt: skip


class GamepadError(RuntimeError):
    """The gamepad cannot be opened or read; names the device and the fix."""


@dataclass(frozen=True)
class InputEvent:
    """One kernel input event: time (s), type, code, value."""

    t: float
    type: int
    code: int
    value: int


def pack(event: InputEvent) -> bytes:
    """The 24-byte record of ``event`` (for writing captures)."""
    sec = int(event.t)
    return EVENT.pack(sec, round((event.t - sec) * 1e6), event.type, event.code, event.value)


def unpack_all(data: bytes) -> list[InputEvent]:
    """Events of ``data`` (whole records only; a partial tail is ignored)."""
    n = len(data) // EVENT.size
    return [
        InputEvent(sec + usec / 1e6, typ, code, value)
        for sec, usec, typ, code, value in EVENT.iter_unpack(data[: n * EVENT.size])
    ]


def eviocgabs(code: int) -> int:
    """The EVIOCGABS(code) ioctl number: _IOR('E', 0x40 + code, struct input_absinfo)."""
    return (2 << 30) | (ABSINFO.size << 16) | (ord("E") << 8) | (0x40 + code)


def default_device() -> str:
    """The first joystick under /dev/input/by-id (else the first event device); GamepadError."""
    found = sorted(glob.glob("/dev/input/by-id/*-event-joystick"))
    if found:
        return found[0]
    raise GamepadError(
        "no gamepad found (/dev/input/by-id/*-event-joystick is empty); plug one in or name "
        "its device: --gamepad /dev/input/eventN"
    )


class EventSource:
    """Events from a device (as they come) or from a capture file (at its recorded pace)."""

    def __init__(self, path: str, now: object = time.monotonic) -> None:
        self.path = path
        try:
            self.fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as exc:
            hint = (
                "add yourself to the 'input' group (sudo usermod -aG input $USER) and log in again"
                if exc.errno == 13
                else "check the path (ls /dev/input/by-id)"
            )
            raise GamepadError(f"cannot open the gamepad {path}: {exc.strerror}; {hint}") from None
        self.replay = stat.S_ISREG(os.fstat(self.fd).st_mode)
        self._now = now
        self._pending: list[InputEvent] = []
        self._t0: tuple[float, float] | None = None  # (first event time, wall time at start)
        if self.replay:
            with open(path, "rb") as f:
                self._pending = unpack_all(f.read())
        self.ended = False

    def abs_range(self, code: int) -> tuple[int, int] | None:
        """(min, max) the device reports for axis ``code``; None for a capture or on error."""
        if self.replay:
            return None
        buf = bytearray(ABSINFO.size)
        try:
            fcntl.ioctl(self.fd, eviocgabs(code), buf)
        except OSError:
            return None
        _value, lo, hi, *_ = ABSINFO.unpack(buf)
        return (lo, hi) if hi > lo else None

    def read_until(self, deadline: float) -> list[InputEvent]:
        """Events that arrive before ``deadline`` (monotonic s); waits until then."""
        if self.replay:
            return self._replay_until(deadline)
        out: list[InputEvent] = []
        buf = b""
        while True:
            left = deadline - self._now()  # type: ignore[operator]
            if left <= 0:
                return out
            ready, _, _ = select.select([self.fd], [], [], left)
            if not ready:
                continue
            try:
                chunk = os.read(self.fd, EVENT.size * 64)
            except BlockingIOError:
                continue
            except OSError as exc:
                raise GamepadError(
                    f"gamepad {self.path} stopped answering: {exc.strerror}"
                ) from None
            if not chunk:
                raise GamepadError(f"gamepad {self.path} was unplugged")
            buf += chunk
            whole = len(buf) // EVENT.size * EVENT.size
            out += unpack_all(buf[:whole])
            buf = buf[whole:]

    def _replay_until(self, deadline: float) -> list[InputEvent]:
        now = self._now()  # type: ignore[operator]
        if self._t0 is None and self._pending:
            self._t0 = (self._pending[0].t, now)
        out: list[InputEvent] = []
        while self._pending:
            ev = self._pending[0]
            assert self._t0 is not None
            due = self._t0[1] + (ev.t - self._t0[0])
            if due > deadline:
                break
            out.append(self._pending.pop(0))
        if not self._pending:
            self.ended = True
        time.sleep(max(deadline - self._now(), 0.0))  # type: ignore[operator]
        return out

    def close(self) -> None:
        """Close the device."""
        os.close(self.fd)
