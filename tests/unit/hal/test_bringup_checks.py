"""Bring-up checks on recorded system output: ip link text, sysfs latency timers, devices."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pytest

from hal.bringup import (
    FAIL,
    NA,
    OK,
    WARN,
    check_can_link,
    check_device_access,
    check_latency_timer,
    parse_ip_link,
)

# iproute2 5.x, a PEAK adapter, link up (as printed by `ip -details link show can0`).
UP_1M = """\
4: can0: <NOARP,UP,LOWER_UP,ECHO> mtu 16 qdisc pfifo_fast state UP mode DEFAULT group default qlen 10
    link/can  promiscuity 0 minmtu 0 maxmtu 0
    can state ERROR-ACTIVE (berr-counter tx 0 rx 0) restart-ms 100
\t  bitrate 1000000 sample-point 0.800
\t  tq 12 prop-seg 31 phase-seg1 32 phase-seg2 16 sjw 1
\t  pcan_usb_fd: tseg1 1..256 tseg2 1..128 sjw 1..128 brp 1..1024 brp-inc 1
\t  clock 80000000 numtxqueues 1 numrxqueues 1 gso_max_size 65536 gso_max_segs 65535
"""
# Older iproute2 wording (kernel can.rst example): flags before state, sample_point.
OLD_500K = """\
2: can1: <NOARP,UP,LOWER_UP,ECHO> mtu 16 qdisc pfifo_fast state UP qlen 10
    link/can
    can <TRIPLE-SAMPLING> state ERROR-PASSIVE restart-ms 0
    bitrate 500000 sample_point 0.875
    tq 125 prop-seg 6 phase-seg1 7 phase-seg2 2 sjw 1
"""
DOWN = """\
5: can0: <NOARP,ECHO> mtu 16 qdisc noop state DOWN mode DEFAULT group default qlen 10
    link/can  promiscuity 0 minmtu 0 maxmtu 0
    can state STOPPED (berr-counter tx 0 rx 0) restart-ms 0
\t  bitrate 1000000 sample-point 0.750
"""
BUS_OFF = UP_1M.replace(
    "ERROR-ACTIVE (berr-counter tx 0 rx 0)", "BUS-OFF (berr-counter tx 248 rx 0)"
)
ETH = """\
2: eth0: <BROADCAST,MULTICAST,UP,LOWER_UP> mtu 1500 qdisc mq state UP mode DEFAULT
    link/ether 00:04:4b:aa:bb:cc brd ff:ff:ff:ff:ff:ff promiscuity 0
"""


def reader(code: int, text: str):
    return lambda _device: (code, text)


def test_ip_link_text_is_parsed_into_state_bitrate_and_counters():
    link = parse_ip_link(UP_1M, "can0")
    assert (link.up, link.can_state, link.bitrate, link.restart_ms) == (
        True,
        "ERROR-ACTIVE",
        1_000_000,
        100,
    )
    assert (link.tx_errors, link.rx_errors, link.is_can) == (0, 0, True)


def test_older_ip_link_wording_is_parsed_too():
    link = parse_ip_link(OLD_500K, "can1")
    assert (link.can_state, link.bitrate, link.restart_ms, link.tx_errors) == (
        "ERROR-PASSIVE",
        500_000,
        0,
        None,
    )


def test_a_link_up_at_the_configured_bitrate_is_ok():
    assert check_can_link("can0", 1_000_000, reader(0, UP_1M)).status == OK


def test_a_link_at_another_bitrate_fails_with_the_command_that_fixes_it():
    check = check_can_link("can0", 500_000, reader(0, UP_1M))
    assert check.status == FAIL
    assert "1000000 bit/s, buses.yaml says 500000" in check.detail
    assert "ip link set can0 up type can bitrate 500000" in check.fix


def test_a_link_that_is_down_fails_with_the_command_that_brings_it_up():
    check = check_can_link("can0", 1_000_000, reader(0, DOWN))
    assert (check.status, check.detail) == (FAIL, "can0 is down")
    assert "sudo ip link set can0 up type can bitrate 1000000" in check.fix


def test_bus_off_fails_and_points_at_termination():
    check = check_can_link("can0", 1_000_000, reader(0, BUS_OFF))
    assert check.status == FAIL and "bus-off" in check.detail and "248" in check.detail
    assert "termination" in check.fix


def test_error_passive_warns():
    check = check_can_link("can1", 500_000, reader(0, OLD_500K))
    assert check.status == WARN and "ERROR-PASSIVE" in check.detail


def test_restart_ms_zero_warns_that_bus_off_is_permanent():
    check = check_can_link(
        "can0",
        1_000_000,
        reader(
            0,
            DOWN.replace("DOWN", "UP")
            .replace("<NOARP,ECHO>", "<NOARP,UP,LOWER_UP,ECHO>")
            .replace("STOPPED", "ERROR-ACTIVE"),
        ),
    )
    assert check.status == WARN and "restart-ms" in check.fix


def test_a_missing_interface_fails_naming_it():
    check = check_can_link("can3", 1_000_000, reader(1, 'Device "can3" does not exist.\n'))
    assert check.status == FAIL and "can3" in check.detail and "dmesg" in check.fix


def test_a_non_can_interface_fails():
    assert check_can_link("eth0", 1_000_000, reader(0, ETH)).status == FAIL


def test_without_ip_the_link_check_warns():
    assert check_can_link("can0", 1_000_000, reader(127, "no ip")).status == WARN


def latency_tree(tmp_path: Path, value: str) -> tuple[Path, str]:
    sysfs = tmp_path / "sys"
    (sysfs / "ttyUSB0").mkdir(parents=True)
    (sysfs / "ttyUSB0" / "latency_timer").write_text(value)
    dev = tmp_path / "dev"
    dev.mkdir()
    (dev / "ttyUSB0").touch()
    link = dev / "usb-FTDI_U2D2-if00-port0"
    link.symlink_to(dev / "ttyUSB0")
    return sysfs, str(link)


@pytest.mark.parametrize(
    ("value", "configured", "status"),
    [("1\n", 1.0, OK), ("4\n", 16.0, WARN), ("16\n", 1.0, FAIL)],
)
def test_latency_timer_is_checked_against_the_configured_one(tmp_path, value, configured, status):
    sysfs, port = latency_tree(tmp_path, value)
    check = check_latency_timer(port, configured, sysfs)
    assert check.status == status
    if status != OK:
        assert "sudo tee" in check.fix and "ttyUSB0/latency_timer" in check.fix


def test_latency_timer_is_not_applicable_to_a_pty():
    assert check_latency_timer("/dev/pts/0", 1.0).status == NA


def test_a_missing_device_fails_with_how_to_find_it():
    check = check_device_access("/dev/ttyUSB9-absent")
    assert check.status == FAIL and "/dev/serial/by-id" in check.fix


def _as_unprivileged_user(fn, *args):
    """``fn(*args)`` in a forked child that dropped to user ``nobody`` (root may open anything)."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: never returns into pytest
        try:
            os.close(read_fd)
            os.setgid(65534)
            os.setuid(65534)
            check = fn(*args)
            os.write(write_fd, json.dumps([check.status, check.fix]).encode())
        finally:
            os._exit(0)
    os.close(write_fd)
    with os.fdopen(read_fd) as pipe:
        data = pipe.read()
    os.waitpid(pid, 0)
    return json.loads(data)


def test_a_device_without_access_fails_with_the_dialout_fix():
    # Not tmp_path: pytest's base directory is private to its user, and the check must see the
    # device exist and be refused, as a user outside the dialout group would.
    with tempfile.TemporaryDirectory() as folder:
        os.chmod(folder, 0o755)
        dev = Path(folder) / "ttyUSB0"
        dev.touch()
        dev.chmod(0o000)
        if os.geteuid() == 0:
            status, fix = _as_unprivileged_user(check_device_access, str(dev))
        else:
            check = check_device_access(str(dev))
            status, fix = check.status, check.fix
    assert status == FAIL and "dialout" in fix
