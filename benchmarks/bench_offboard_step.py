"""Offboard service step: fusion + path tracker + controller + supervisor + encode + publish.

Runs :meth:`OffboardService.step` against a real zenoh session on loopback (a second session
subscribes to the commands, as the onboard would). Mocap samples along the path and onboard
heartbeats are pushed between steps, outside the timed region. Prints JSON and merges it into
``benchmarks/results.json`` under the key ``offboard_step`` (other keys are kept).

    python benchmarks/bench_offboard_step.py [--steps N] [--controller NAME] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import platform
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).resolve().parent / "results.json"


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def bench(steps: int, controller_name: str, path_name: str) -> dict:
    """Time ``steps`` service steps; percentiles in µs."""
    from hal.robot import load_robot
    from offboard.controllers import controller_from_config
    from offboard.mocap.base import MocapSample, PushSource
    from offboard.paths import make_path
    from offboard.service import OffboardService
    from offboard.simulated_config import load_simulated_config
    from onboard.locomotion.config import load_locomotion_config
    from wire.clock import LockstepClock
    from wire.link import Link, LinkConfig
    from wire.protocol import Heartbeat, Role, Sender, cmd_key, heartbeat_key

    cfg = load_simulated_config()
    hl = cfg.highlevel
    path = make_path(path_name, hl.path.spacing, hl.path)
    limits = load_locomotion_config(load_robot("salamander")).limits
    controller = controller_from_config(controller_name, cfg, limits)
    ep = f"tcp/127.0.0.1:{_port()}"
    received = [0]
    with Link(LinkConfig(listen=[ep])) as onboard, Link(LinkConfig(connect=[ep])) as link:
        onboard.subscribe(cmd_key("bench"), lambda _k, _p: received.__setitem__(0, received[0] + 1))
        hb_pub = onboard.publisher(heartbeat_key("bench", "onboard"))
        hb_sender = Sender()
        source = PushSource()
        source.start()
        t_fake = [0.0]
        service = OffboardService(
            cfg,
            link,
            path,
            controller,
            LockstepClock(cfg.loop.control_period_s),
            robot_id="bench",
            source=source,
            monotonic=lambda: t_fake[0],
        )
        service._subscribe()
        time.sleep(0.5)  # let the sessions connect
        dt = service.tick_period
        s_along = np.linspace(0.0, path.length * 0.9, steps)
        out = np.empty(steps)
        for k in range(steps):
            t_fake[0] = k * dt
            x, y = path.point_xy(float(s_along[k]))
            heading = path.heading_at(max(0, service.tracker.manager.index))
            q = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
            source.push(MocapSample("salamander", t_fake[0], t_fake[0], np.array([x, y, 0.1]), q))
            hb_pub(hb_sender.seal(Heartbeat(Role.ONBOARD, t_fake[0]), time.time_ns()))
            time.sleep(0.0005)  # the heartbeat's zenoh callback runs before the step
            t0 = time.perf_counter_ns()
            verdict = service.step()
            out[k] = (time.perf_counter_ns() - t0) / 1e3
            if not verdict.ok and verdict.cause != "complete":
                raise RuntimeError(f"supervisor stopped the benchmark: {verdict.reason}")
        time.sleep(0.2)
    walk = service.highlevel.commands_walk
    return {
        "command": "python benchmarks/bench_offboard_step.py",
        "date": time.strftime("%Y-%m-%d"),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "what": "OffboardService.step: PoseFusion + PathTracker + controller + Supervisor + "
        "Sender.seal + zenoh put (Command and Heartbeat) on loopback",
        "controller": controller_name,
        "path": path_name,
        "steps": steps,
        "walking_steps": walk,
        "commands_received": received[0],
        "median_us": round(float(np.median(out)), 1),
        "p99_us": round(float(np.percentile(out, 99)), 1),
        "max_us": round(float(np.max(out)), 1),
    }


def main() -> None:
    """Run the benchmark and merge its result into results.json."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--controller", default="pure-pursuit")
    p.add_argument("--path", default="sine")
    p.add_argument("--no-write", action="store_true", help="print only; leave results.json")
    a = p.parse_args()
    result = {c: bench(a.steps, c, a.path) for c in (a.controller, "pi")}
    print(json.dumps(result, indent=2))
    if not a.no_write:
        store("offboard_step", result)


if __name__ == "__main__":
    main()
