"""Bring-up checks of the hardware side (what ``salamander doctor`` reports), each with its fix.

Parsing is pure (``parse_ip_link`` takes the text of ``ip -details link show DEV``); the checks
take their readers as arguments so they run against recorded output as well as the real system.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

OK, WARN, FAIL, NA = "ok", "warn", "fail", "n/a"

#: the serial adapter latency the driver is tuned for (ms)
RECOMMENDED_LATENCY_MS = 1


@dataclass(frozen=True)
class Check:
    """One check: what was checked, its status (ok, warn, fail, n/a), what was seen, the fix."""

    name: str
    status: str
    detail: str
    fix: str = ""


@dataclass(frozen=True)
class CanLink:
    """What ``ip -details link show`` says about a CAN interface."""

    name: str
    up: bool
    can_state: str | None  # ERROR-ACTIVE, ERROR-WARNING, ERROR-PASSIVE, BUS-OFF, STOPPED
    bitrate: int | None
    restart_ms: int | None
    tx_errors: int | None
    rx_errors: int | None
    is_can: bool


def parse_ip_link(text: str, name: str) -> CanLink:
    """Parse ``ip -details link show NAME`` output (iproute2 text format)."""
    flags = re.search(r"<([^>]*)>", text)
    up = bool(flags and "UP" in flags.group(1).split(","))
    state = re.search(r"\bcan\s+(?:<[^>]*>\s+)?state\s+(\S+)", text)
    bitrate = re.search(r"\bbitrate\s+(\d+)", text)
    restart = re.search(r"\brestart-ms\s+(\d+)", text)
    berr = re.search(r"berr-counter\s+tx\s+(\d+)\s+rx\s+(\d+)", text)
    return CanLink(
        name=name,
        up=up,
        can_state=state.group(1) if state else None,
        bitrate=int(bitrate.group(1)) if bitrate else None,
        restart_ms=int(restart.group(1)) if restart else None,
        tx_errors=int(berr.group(1)) if berr else None,
        rx_errors=int(berr.group(2)) if berr else None,
        is_can="link/can" in text,
    )


def read_ip_link(device: str) -> tuple[int, str]:
    """Run ``ip -details link show DEVICE``: (exit code, stdout + stderr); (127, why) without ip."""
    ip = shutil.which("ip")
    if ip is None:
        return 127, "the ip command (iproute2) is not installed"
    proc = subprocess.run(
        [ip, "-details", "link", "show", device], capture_output=True, text=True, timeout=5
    )
    return proc.returncode, proc.stdout + proc.stderr


def check_can_link(
    device: str, bitrate: int, read: Callable[[str], tuple[int, str]] = read_ip_link
) -> Check:
    """The SocketCAN interface exists, is up, not bus-off, at the configured bitrate."""
    name = f"CAN link {device}"
    setup = f"sudo ip link set {device} up type can bitrate {bitrate} restart-ms 100"
    code, text = read(device)
    if code == 127:
        return Check(name, WARN, text, "install iproute2 to let doctor check CAN links")
    if code != 0:
        return Check(
            name,
            FAIL,
            f"no interface {device}: {text.strip()}",
            f"plug in the adapter / load its driver (dmesg), then: {setup}",
        )
    link = parse_ip_link(text, device)
    if not link.is_can:
        return Check(name, FAIL, f"{device} is not a CAN interface", "check --channel / buses.yaml")
    if not link.up:
        return Check(name, FAIL, f"{device} is down", setup)
    if link.can_state == "BUS-OFF":
        return Check(
            name,
            FAIL,
            f"{device} is bus-off (tx/rx errors {link.tx_errors}/{link.rx_errors})",
            "check termination (60 ohm between CAN_H and CAN_L, power off), wiring and that every "
            f"node uses {bitrate} bit/s; then sudo ip link set {device} type can restart",
        )
    if link.bitrate != bitrate:
        return Check(
            name,
            FAIL,
            f"{device} runs at {link.bitrate} bit/s, buses.yaml says {bitrate}",
            f"sudo ip link set {device} down; {setup}",
        )
    if link.can_state in ("ERROR-PASSIVE", "ERROR-WARNING"):
        return Check(
            name,
            WARN,
            f"{device} is {link.can_state} (tx/rx errors {link.tx_errors}/{link.rx_errors})",
            "errors on the bus: check termination, wiring and stubs",
        )
    if not link.restart_ms:
        return Check(
            name,
            WARN,
            f"{device} up at {bitrate} bit/s, but restart-ms is 0: after a bus-off it stays off",
            f"sudo ip link set {device} type can restart-ms 100 (with the link down)",
        )
    return Check(name, OK, f"{device} up, {link.can_state}, {bitrate} bit/s")


def usb_serial_name(port: str) -> str | None:
    """``ttyUSB0`` for ``/dev/ttyUSB0`` or a ``/dev/serial/by-id`` link to it; None otherwise."""
    real = os.path.basename(os.path.realpath(port))
    return real if real.startswith(("ttyUSB", "ttyACM")) else None


def check_latency_timer(
    port: str, configured_ms: float, sysfs: Path = Path("/sys/bus/usb-serial/devices")
) -> Check:
    """The USB-serial adapter's latency timer: at most what buses.yaml assumes, ideally 1 ms."""
    name = f"latency timer of {port}"
    tty = usb_serial_name(port)
    path = sysfs / tty / "latency_timer" if tty else None
    if path is None or not path.is_file():
        return Check(name, NA, f"{port} is not a USB-serial adapter with a latency timer")
    try:
        value = int(path.read_text().strip())
    except (OSError, ValueError) as exc:
        return Check(
            name, WARN, f"cannot read {path}: {exc}", f"check {path} exists and is readable"
        )
    fix = (
        f"echo {RECOMMENDED_LATENCY_MS} | sudo tee {path} (or a udev rule "
        f'ATTR{{device/latency_timer}}="{RECOMMENDED_LATENCY_MS}"), and latency_timer_ms: '
        f"{RECOMMENDED_LATENCY_MS} in buses.yaml"
    )
    if value > configured_ms:
        return Check(
            name,
            FAIL,
            f"{value} ms, but buses.yaml assumes {configured_ms:g} ms: replies would time out",
            fix,
        )
    if value > RECOMMENDED_LATENCY_MS:
        return Check(name, WARN, f"{value} ms (each read waits up to that long)", fix)
    return Check(name, OK, f"{value} ms")


def check_device_access(port: str) -> Check:
    """The serial device exists and this user may read and write it."""
    name = f"permissions of {port}"
    if not os.path.exists(port):
        return Check(
            name,
            FAIL,
            f"{port} does not exist",
            "plug in the adapter, check dmesg, or pass --port (ls /dev/serial/by-id/)",
        )
    if not os.access(port, os.R_OK | os.W_OK):
        return Check(
            name,
            FAIL,
            f"no read/write access to {port}",
            "sudo usermod -aG dialout $USER and log in again (or a udev rule with MODE=0660)",
        )
    return Check(name, OK, f"{port} readable and writable")
