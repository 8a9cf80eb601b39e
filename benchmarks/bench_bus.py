"""Per-tick bus time of the can and dynamixel drivers against their emulators, and bus loads.

A tick is write_targets + read_state of 19 joints. The emulators run in a thread of this process
(python-can's virtual bus is in-process only), so the times include the emulator's Python work
sharing the GIL: they bound the driver's overhead, not the wire time, which is computed from the
frame arithmetic. Prints JSON and merges it into benchmarks/results.json under "bus".

    /tmp/venv/bin/python benchmarks/bench_bus.py [--ticks 2000]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from hal.drivers import dynamixel_protocol as dx
from hal.drivers.can import CanDriver, load_can_config
from hal.drivers.dynamixel import DynamixelDriver, load_dynamixel_config
from hal.drivers.mit_protocol import bus_load, frame_bits_worst_case
from hal.emulators.can_motor import emulate_driver_buses
from hal.emulators.dynamixel_chain import EmulatedDynamixelChain
from hal.robot import load_robot

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).resolve().parent / "results.json"
RATE_HZ = 200.0


def time_ticks(driver: Any, ticks: int) -> dict[str, float]:
    """Median and p99 (µs) of write+read ticks around a slow sine on every joint."""
    driver.open()
    driver.enable()
    centre = driver.last_target
    samples = np.empty(ticks)
    try:
        for k in range(ticks):
            target = centre + 0.05 * np.sin(2 * np.pi * k / 200.0)
            t0 = time.perf_counter_ns()
            driver.write_targets(target)
            driver.read_state()
            samples[k] = (time.perf_counter_ns() - t0) / 1e3
    finally:
        driver.close()
    return {
        "median_us": round(float(np.median(samples)), 1),
        "p99_us": round(float(np.percentile(samples, 99)), 1),
        "ticks": ticks,
    }


def bench_can(robot: Any, ticks: int) -> dict[str, Any]:
    cfg = dataclasses.replace(load_can_config(robot), interface="virtual", reply_timeout=0.05)
    tag = uuid.uuid4().hex[:6]
    driver = CanDriver(robot, config=cfg, channel_map={c: f"{tag}-{c}" for c in ("can0", "can1")})
    buses = emulate_driver_buses(driver)
    for bus in buses.values():
        bus.start()
    try:
        timing = time_ticks(driver, ticks)
    finally:
        for bus in buses.values():
            bus.stop()
    per_channel = {}
    for ch in driver.channels:
        n = sum(1 for m in driver.motors if m.channel == ch)
        load = bus_load({8: n * RATE_HZ, 6: n * RATE_HZ}, cfg.bitrate)
        per_channel[ch] = {"motors": n, "load_percent": round(100 * load, 1)}
    n = len(driver.motors)
    return {
        "emulated_tick": timing,
        "bitrate": cfg.bitrate,
        "frame_bits_worst_case": {
            "command_8_bytes": frame_bits_worst_case(8),
            "reply_6_bytes": frame_bits_worst_case(6),
        },
        "load_at_200hz_single_channel_percent": round(
            100 * bus_load({8: n * RATE_HZ, 6: n * RATE_HZ}, cfg.bitrate), 1
        ),
        "load_at_200hz_per_channel": per_channel,
    }


def bench_dynamixel(robot: Any, ticks: int) -> dict[str, Any]:
    cfg = load_dynamixel_config(robot)
    chain = EmulatedDynamixelChain(robot.servo_ids).start()
    try:
        timing = time_ticks(DynamixelDriver(robot, port=chain.port), ticks)
    finally:
        chain.stop()
    n = len(robot.servo_ids)
    return {
        "emulated_tick": timing,
        "baudrate": cfg.baudrate,
        "wire_bytes_per_tick": dx.tick_wire_bytes(n, 8),
        "wire_time_us": {
            str(b): round(1e6 * dx.tick_wire_time(n, 8, b), 1)
            for b in (1_000_000, 2_000_000, 4_000_000)
        },
        "bus_use_at_200hz_percent": round(100 * dx.tick_wire_time(n, 8, cfg.baudrate) * RATE_HZ, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    robot = load_robot()
    result = {
        "can": bench_can(robot, args.ticks),
        "dynamixel": bench_dynamixel(robot, args.ticks),
        "joints": len(robot.joint_names),
        "rate_hz": RATE_HZ,
        "machine": {"python": platform.python_version(), "cpu": platform.machine()},
        "date": time.strftime("%Y-%m-%d"),
    }
    print(json.dumps(result, indent=2))
    store("bus", result)


if __name__ == "__main__":
    main()
