"""SocketCAN error frames (``linux/can/error.h``), pure: decode their class into text and flags.

An error frame has ``CAN_ERR_FLAG`` set in its CAN id (python-can: ``is_error_frame``); the other
id bits name the error classes, the 8 data bytes give the details::

    data[0] lost-arbitration bit | data[1] controller status | data[2..3] protocol violation
    data[4] transceiver status  | data[6] tx error counter  | data[7] rx error counter

The kernel only delivers the classes asked for with the ``CAN_RAW_ERR_FILTER`` socket option.
"""

from __future__ import annotations

from dataclasses import dataclass

CAN_ERR_FLAG = 0x20000000
CAN_ERR_MASK = 0x1FFFFFFF

# error classes (CAN id bits)
CAN_ERR_TX_TIMEOUT = 0x001
CAN_ERR_LOSTARB = 0x002
CAN_ERR_CRTL = 0x004
CAN_ERR_PROT = 0x008
CAN_ERR_TRX = 0x010
CAN_ERR_ACK = 0x020
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CNT = 0x200

# controller problems (data[1])
CAN_ERR_CRTL_RX_OVERFLOW = 0x01
CAN_ERR_CRTL_TX_OVERFLOW = 0x02
CAN_ERR_CRTL_RX_WARNING = 0x04
CAN_ERR_CRTL_TX_WARNING = 0x08
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20
CAN_ERR_CRTL_ACTIVE = 0x40

#: the classes the CAN driver asks SocketCAN for (all of them)
ERROR_MASK = CAN_ERR_MASK

CLASSES: dict[int, str] = {
    CAN_ERR_TX_TIMEOUT: "tx timeout",
    CAN_ERR_LOSTARB: "lost arbitration",
    CAN_ERR_CRTL: "controller problem",
    CAN_ERR_PROT: "protocol violation",
    CAN_ERR_TRX: "transceiver status",
    CAN_ERR_ACK: "no ACK on transmission",
    CAN_ERR_BUSOFF: "bus-off",
    CAN_ERR_BUSERROR: "bus error",
    CAN_ERR_RESTARTED: "controller restarted",
    CAN_ERR_CNT: "error counters",
}
CONTROLLER: dict[int, str] = {
    CAN_ERR_CRTL_RX_OVERFLOW: "rx buffer overflow",
    CAN_ERR_CRTL_TX_OVERFLOW: "tx buffer overflow",
    CAN_ERR_CRTL_RX_WARNING: "rx error warning",
    CAN_ERR_CRTL_TX_WARNING: "tx error warning",
    CAN_ERR_CRTL_RX_PASSIVE: "rx error-passive",
    CAN_ERR_CRTL_TX_PASSIVE: "tx error-passive",
    CAN_ERR_CRTL_ACTIVE: "back to error-active",
}


@dataclass(frozen=True)
class CanErrorFrame:
    """A decoded error frame: class bits, controller status bits and the error counters."""

    classes: int
    controller: int
    tx_errors: int | None
    rx_errors: int | None

    @property
    def bus_off(self) -> bool:
        """The controller went bus-off: it no longer sends or acknowledges anything."""
        return bool(self.classes & CAN_ERR_BUSOFF)

    @property
    def error_passive(self) -> bool:
        """The controller is error-passive in rx or tx."""
        return bool(self.controller & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))

    @property
    def warning(self) -> bool:
        """An error counter passed the warning level (96)."""
        return bool(self.controller & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING))

    def names(self) -> list[str]:
        """The class names, in bit order."""
        return [text for bit, text in CLASSES.items() if self.classes & bit]

    def describe(self) -> str:
        """Human text: classes, controller details and counters."""
        parts = self.names() or [f"unknown error class 0x{self.classes:X}"]
        if self.classes & CAN_ERR_CRTL:
            detail = [text for bit, text in CONTROLLER.items() if self.controller & bit]
            if detail:
                parts[parts.index("controller problem")] = (
                    f"controller problem ({', '.join(detail)})"
                )
        if self.tx_errors is not None:
            parts.append(f"tx/rx error counters {self.tx_errors}/{self.rx_errors}")
        return ", ".join(parts)


def decode_error_frame(arbitration_id: int, data: bytes) -> CanErrorFrame:
    """Decode an error frame's id (with or without ``CAN_ERR_FLAG``) and data (0-8 bytes)."""
    raw = bytes(data) + bytes(8 - min(len(data), 8))
    classes = arbitration_id & CAN_ERR_MASK
    # Counters are valid with CAN_ERR_CNT, and drivers also fill them in controller frames.
    has_counters = bool(classes & (CAN_ERR_CNT | CAN_ERR_CRTL)) and len(data) >= 8
    return CanErrorFrame(
        classes=classes,
        controller=raw[1] if classes & CAN_ERR_CRTL else 0,
        tx_errors=raw[6] if has_counters else None,
        rx_errors=raw[7] if has_counters else None,
    )


def error_frame_fields(
    classes: int, controller: int = 0, tx_errors: int = 0, rx_errors: int = 0
) -> tuple[int, bytes]:
    """The (CAN id without the flag, 8 data bytes) of an error frame, as a kernel would send it."""
    data = bytearray(8)
    data[1] = controller & 0xFF
    data[6] = tx_errors & 0xFF
    data[7] = rx_errors & 0xFF
    return classes & CAN_ERR_MASK, bytes(data)
