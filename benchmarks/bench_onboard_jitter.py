"""Onboard loop period jitter at 200 Hz in real time (MuJoCo driver in realtime mode, walking).

Runs the real OnboardService (RealClock, absolute deadlines) for ``--seconds`` while a commander
thread in the same process sends walking commands at 10 Hz over zenoh on loopback, and reports the
loop period p50/p99/max, the p99 of |period - 5 ms|, and overruns.

Run: ``python benchmarks/bench_onboard_jitter.py [--seconds 20]``. Prints JSON and merges it into
``benchmarks/results.json`` under ``onboard_jitter`` (other keys are kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).with_name("results.json")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def measure(seconds: float) -> dict[str, object]:
    """Run the service for ``seconds`` and return its loop statistics."""
    from hal.robot import load_robot
    from onboard.config import OnboardLinkConfig, load_onboard_config
    from onboard.service import OnboardService, build_driver
    from simulation.mocap_stream import MocapStreamConfig
    from simulation.onboard_extras import simulated_robot_extras
    from wire.link import Link, LinkConfig
    from wire.protocol import Command, EStop, EStopAction, Mode, Sender, cmd_key, estop_key

    cfg = load_onboard_config()
    n_ticks = int(seconds * cfg.loop.rate_hz) + 100
    cfg = dataclasses.replace(
        cfg,
        robot_id="jitter",
        link=OnboardLinkConfig(listen=[f"tcp/127.0.0.1:{_free_port()}"]),
        loop=dataclasses.replace(cfg.loop, stats_window=n_ticks),
    )
    robot = load_robot(cfg.robot)
    driver, clock = build_driver(cfg, robot, "realtime")
    extras = simulated_robot_extras(driver, MocapStreamConfig())  # as `salamander onboard`
    svc = OnboardService(cfg, driver, robot, clock, Link(cfg.link), **extras)
    stop = threading.Event()
    modes: set[str] = set()

    def commander() -> None:
        sender = Sender()
        with Link(LinkConfig(connect=list(cfg.link.listen))) as link:
            put = link.publisher(cmd_key("jitter"))
            arm = link.publisher(estop_key("jitter"))
            while not stop.is_set():
                if not svc.modes.armed:  # the robot starts disarmed: the operator arms it
                    arm(sender.seal(EStop(EStopAction.ARM), time.time_ns()))
                put(sender.seal(Command(0.05, 0.05, 0.05), time.time_ns()))
                modes.add(svc.modes.mode.name)
                stop.wait(0.1)

    svc.start()
    thread = threading.Thread(target=commander, daemon=True)
    thread.start()
    try:
        svc.run(until=seconds)
    finally:
        stop.set()
        thread.join()
    periods = np.fromiter(svc._periods, float)
    period = cfg.period
    dev = np.abs(periods - period)
    return {
        "what": "OnboardService loop period, mujoco driver realtime, RealClock, walking at 10 Hz cmds",
        "rate_hz": cfg.loop.rate_hz,
        "seconds": seconds,
        "ticks": int(len(periods) + 1),
        "period_p50_ms": round(float(np.percentile(periods, 50)) * 1e3, 4),
        "period_p99_ms": round(float(np.percentile(periods, 99)) * 1e3, 4),
        "period_max_ms": round(float(periods.max()) * 1e3, 4),
        "jitter_p99_ms": round(float(np.percentile(dev, 99)) * 1e3, 4),
        "overruns": int(clock.overruns),
        "skipped": int(getattr(clock, "skipped", 0)),
        "walked": Mode.WALK.name in modes,
        "date": time.strftime("%Y-%m-%d"),
        "machine": {"cpu": platform.machine(), "python": platform.python_version()},
        # Other work on the machine skews the tail: record how busy it was.
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    """CLI entry: measure and merge into results.json."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    res = measure(args.seconds)
    print(json.dumps(res, indent=2))
    store("onboard_jitter", res)


if __name__ == "__main__":
    main()
