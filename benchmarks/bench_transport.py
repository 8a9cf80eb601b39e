"""Command transport latency: publish in one process -> accepted by the onboard's validator in another.

The receiver is a child process with the onboard's receive path (zenoh subscriber callback ->
``CommandValidator.accept`` under a lock), on tcp/127.0.0.1 with multicast scouting off. Both
processes stamp ``time.perf_counter_ns()`` (CLOCK_MONOTONIC, shared by the processes of one
host): at ``put`` in the sender, after ``accept`` in the receiver.

Run: ``python benchmarks/bench_transport.py [--n 4000] [--rate 200]``. Prints JSON and merges it
into ``benchmarks/results.json`` under ``transport`` (other keys are kept).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).with_name("results.json")
ROBOT_ID = "bench"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def child(port: int, n: int) -> None:
    """The receiving side: accept commands, print {seq: accept_ns} as JSON when done."""
    from onboard.link import Link, LinkConfig
    from onboard.protocol import CommandValidator, ProtocolError, ValidatorConfig, cmd_key

    validator = CommandValidator(ValidatorConfig())
    lock = threading.Lock()
    accepted: dict[int, int] = {}
    done = threading.Event()

    def on_cmd(_key: str, payload: bytes) -> None:
        with lock:
            try:
                cmd = validator.accept(payload, time.time_ns())
            except ProtocolError:
                return
            accepted[cmd.header.seq] = time.perf_counter_ns()
            if len(accepted) >= n:
                done.set()

    with Link(LinkConfig(listen=[f"tcp/127.0.0.1:{port}"])) as link:
        link.subscribe(cmd_key(ROBOT_ID), on_cmd)
        print("ready", flush=True)
        done.wait(timeout=120.0)
        with lock:
            out = {"accepted": accepted, "rejections": validator.rejections}
    print(json.dumps(out), flush=True)


def measure(n: int, rate: float) -> dict[str, object]:
    """Spawn the receiver, publish ``n`` commands at ``rate`` Hz (after a warm-up), collect."""
    from onboard.link import Link, LinkConfig
    from onboard.protocol import Command, Sender, cmd_key

    port = _free_port()
    warm = 200
    proc = subprocess.Popen(
        [sys.executable, __file__, "--child", "--port", str(port), "--n", str(n + warm)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError("receiver did not start")
        sent: dict[int, int] = {}
        sender = Sender()
        with Link(LinkConfig(connect=[f"tcp/127.0.0.1:{port}"])) as link:
            # The QoS the offboard uses for commands (docs/protocol.md): express, REAL_TIME, DROP.
            put = link.publisher(cmd_key(ROBOT_ID), urgent=True)
            time.sleep(1.0)  # let the session connect and the declarations propagate
            period = 1.0 / rate
            t0 = time.perf_counter()
            for k in range(n + warm):
                deadline = t0 + k * period
                while (delay := deadline - time.perf_counter()) > 0:
                    time.sleep(delay)
                buf = sender.seal(Command(0.05, 0.05, 0.0), time.time_ns())
                sent[sender.seq] = time.perf_counter_ns()
                put(buf)
            out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    result = json.loads(out.strip().splitlines()[-1])
    acc = {int(k): v for k, v in result["accepted"].items()}
    lat = np.array([acc[s] - sent[s] for s in sorted(acc) if s > warm and s in sent]) / 1e6
    return {
        "what": "Command publish (express, REAL_TIME) -> CommandValidator.accept in another "
        "process, loopback tcp",
        "messages": int(n),
        "rate_hz": rate,
        "received": len(lat),
        "lost": int(n - len(lat)),
        "p50_ms": round(float(np.percentile(lat, 50)), 3),
        "p99_ms": round(float(np.percentile(lat, 99)), 3),
        "max_ms": round(float(lat.max()), 3),
        "target_p99_ms": 2.0,
        "rejections": result["rejections"],
        "date": time.strftime("%Y-%m-%d"),
        "machine": {"cpu": platform.machine(), "python": platform.python_version()},
        # Other work on the machine skews the tail: record how busy it was.
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    """CLI entry: measure (or run the child) and merge into results.json."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.port, args.n)
        return
    res = measure(args.n, args.rate)
    print(json.dumps(res, indent=2))
    store("transport", res)


if __name__ == "__main__":
    main()
