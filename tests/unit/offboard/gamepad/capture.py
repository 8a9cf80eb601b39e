"""Gamepad captures as the kernel writes them, packed here from the kernel's struct layout
(``struct input_event``: timeval, u16 type, u16 code, s32 value), not with the project's code."""

from __future__ import annotations

import struct

EV_SYN, EV_KEY, EV_ABS = 0, 1, 3  # linux/input-event-codes.h
ABS_X, ABS_Y, ABS_RX = 0, 1, 3
BTN_EAST, BTN_TL, BTN_SELECT, BTN_START = 0x131, 0x136, 0x13A, 0x13B


def record(*events: tuple[float, int, int, int]) -> bytes:
    """Events (t, type, code, value), each followed by a SYN_REPORT."""
    out = b""
    for t, typ, code, value in events:
        sec, usec = int(t), round((t - int(t)) * 1e6)
        out += struct.pack("@llHHi", sec, usec, typ, code, value)
        out += struct.pack("@llHHi", sec, usec, EV_SYN, 0, 0)
    return out
