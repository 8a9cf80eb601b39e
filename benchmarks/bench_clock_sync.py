"""Clock offset estimation over the heartbeat exchange, against a real `salamander onboard`.

A child process runs the onboard (MuJoCo, real time, loopback zenoh). This process plays an
operator tool whose wall clock is shifted by S (``ClockExchange`` with a shifted ``wall_ns``; the
robot's clock is the real one), once per trial with a fresh session: it starts sending
heartbeats and waits for the first State that carries the onboard's estimate of its clock.
Figures per shift: time from the first heartbeat to that State, the estimate's error
|offset - S| and its reported uncertainty, and the tool's own estimate error.

Run: ``python benchmarks/bench_clock_sync.py [--trials 20]``. Prints JSON and merges it into
``benchmarks/results.json`` under ``clock_sync``.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import merge

ROBOT_ID = "bench-clock"
SHIFTS_S = (-3600.0, -3.0, -0.15, 0.06, 3.0, 3600.0)


def _summary(values: list[float], scale: float, unit: str) -> dict[str, float]:
    a = np.asarray(values) * scale
    return {
        f"median_{unit}": round(float(np.median(a)), 3),
        f"p99_{unit}": round(float(np.percentile(a, 99)), 3),
        f"max_{unit}": round(float(a.max()), 3),
    }


def main() -> None:
    """Start the onboard, run the trials, store the figures."""
    from salamander.commands.onboard import READY_LINE
    from simulation.processes import Child, free_port
    from wire.clock_exchange import ClockExchange
    from wire.link import Link, LinkConfig
    from wire.protocol import ProtocolError, Role, Sender, State, decode, state_key

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="trials per clock shift (default 20)")
    args = ap.parse_args()

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    onboard = Child(
        "onboard",
        ["onboard", "--driver", "mujoco", "--robot-id", ROBOT_ID, "--zenoh-listen", endpoint],
    )
    try:
        if not onboard.wait_for_line(READY_LINE, 60.0):
            raise RuntimeError(f"onboard did not start:\n{onboard.stderr_tail()}")
        states: list[tuple[float, State]] = []
        lock = threading.Lock()

        def on_state(_key: str, payload: bytes) -> None:
            try:
                s = decode(payload, State)
            except ProtocolError:
                return
            with lock:
                states.append((time.monotonic(), s))

        out: dict[str, object] = {}
        with Link(LinkConfig(connect=[endpoint])) as link:
            link.subscribe(state_key(ROBOT_ID), on_state)
            time.sleep(1.0)  # let the session connect
            for shift in SHIFTS_S:
                converge, err_robot, unc, err_tool = [], [], [], []
                shift_ns = round(shift * 1e9)
                for _ in range(args.trials):
                    sender = Sender()
                    ex = ClockExchange(
                        link,
                        ROBOT_ID,
                        sender,
                        Role.OPERATOR,
                        wall_ns=lambda s=shift_ns: time.time_ns() + s,
                    )
                    t0 = time.monotonic()
                    est = ex.sync(5.0)
                    if est is None:
                        raise RuntimeError(f"no clock exchange with the onboard (shift {shift} s)")
                    found = None
                    while found is None and time.monotonic() - t0 < 5.0:
                        ex.send_heartbeat()
                        time.sleep(0.01)
                        with lock:
                            recent = [(rx, s) for rx, s in states if rx >= t0]
                        for rx, s in recent:
                            c = [c for c in s.clocks if c.session == sender.session]
                            if c:
                                found = (rx, c[0])
                                break
                    if found is None:
                        raise RuntimeError(f"State never carried the estimate (shift {shift} s)")
                    rx, c = found
                    converge.append(rx - t0)
                    err_robot.append(abs(c.offset_s - shift))
                    unc.append(c.uncertainty_s)
                    err_tool.append(abs(est.offset_ns / 1e9 + shift))
                out[f"shift_{shift:+g}s"] = {
                    "first_heartbeat_to_state_with_estimate": _summary(converge, 1.0, "s"),
                    "onboard_estimate_error": _summary(err_robot, 1e3, "ms"),
                    "onboard_reported_uncertainty": _summary(unc, 1e3, "ms"),
                    "tool_estimate_error": _summary(err_tool, 1e3, "ms"),
                    "trials": args.trials,
                }
        result = {
            "command": f"python benchmarks/bench_clock_sync.py --trials {args.trials}",
            "what": "heartbeat clock exchange with a real onboard on loopback; the tool's wall "
            "clock shifted in-process (the machine was shared with other jobs)",
            **out,
        }
        merge("clock_sync", result)
        print(json.dumps(result, indent=2))
    finally:
        onboard.stop(timeout=10.0)


if __name__ == "__main__":
    main()
