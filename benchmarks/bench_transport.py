"""Command transport latency: publish in one process -> accepted by the onboard's validator in another.

The receiver is a child process with the onboard's receive path (zenoh subscriber callback ->
``CommandValidator.accept`` under a lock), on tcp/127.0.0.1 with multicast scouting off. Both
processes stamp ``time.perf_counter_ns()`` (CLOCK_MONOTONIC, shared by the processes of one
host): at ``put`` in the sender, after ``accept`` in the receiver.

The secure link is measured side by side: rounds of plaintext tcp and of mutual TLS with the
zenoh ACL (``wire.security``: robot-bench receives, planner-bench sends, keys made for the run)
alternate, so both see the same machine load, and the latencies of each kind are pooled.

Run: ``python benchmarks/bench_transport.py [--n 4000] [--rate 200] [--rounds 2]``. Prints JSON
and merges it into ``benchmarks/results.json`` under ``transport`` (tcp) and ``transport_tls``
(tls, with the tcp figures of the same run and the overhead); other keys are kept.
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


def _link_config(keys: str | None, identity: str, **endpoints: list[str]) -> object:
    from wire.link import LinkConfig
    from wire.security import SecurityConfig

    proto = "tcp" if keys is None else "tls"
    eps = {k: [e.replace("tcp/", f"{proto}/") for e in v] for k, v in endpoints.items()}
    return LinkConfig(**eps, security=SecurityConfig(dir=keys, identity=identity if keys else None))


def child(port: int, n: int, keys: str | None = None) -> None:
    """The receiving side: accept commands, print {seq: accept_ns} as JSON when done."""
    from wire.link import Link
    from wire.protocol import CommandValidator, ProtocolError, ValidatorConfig, cmd_key

    validator = CommandValidator(ValidatorConfig())
    lock = threading.Lock()
    accepted: dict[int, int] = {}
    done = threading.Event()

    def on_cmd(_key: str, payload: bytes, sender: str | None) -> None:
        with lock:
            try:
                cmd = validator.accept(payload, time.time_ns(), sender)
            except ProtocolError:
                return
            accepted[cmd.header.seq] = time.perf_counter_ns()
            if len(accepted) >= n:
                done.set()

    cfg = _link_config(keys, f"robot-{ROBOT_ID}", listen=[f"tcp/127.0.0.1:{port}"])
    with Link(cfg) as link:
        link.subscribe_from(cmd_key(ROBOT_ID), on_cmd)
        print("ready", flush=True)
        # A command dropped under load never arrives: stop 2 s after the last one that did.
        t_start = time.monotonic()
        while not done.wait(0.5):
            with lock:
                last = max(accepted.values(), default=None)
            quiet_s = (time.perf_counter_ns() - last) / 1e9 if last is not None else 0.0
            if quiet_s > 2.0 or time.monotonic() - t_start > 120.0:
                break
        with lock:
            out = {"accepted": accepted, "rejections": validator.rejections}
    print(json.dumps(out), flush=True)


def latencies(n: int, rate: float, keys: str | None = None) -> tuple[np.ndarray, dict]:
    """Spawn the receiver, publish ``n`` commands at ``rate`` Hz (after a warm-up); the
    latencies (ms) and the receiver's rejections."""
    from wire.link import Link
    from wire.protocol import Command, Sender, cmd_key

    port = _free_port()
    warm = 200
    argv = [sys.executable, __file__, "--child", "--port", str(port), "--n", str(n + warm)]
    proc = subprocess.Popen(
        [*argv, *(["--keys", keys] if keys else [])], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError("receiver did not start")
        sent: dict[int, int] = {}
        sender = Sender()
        cfg = _link_config(keys, f"planner-{ROBOT_ID}", connect=[f"tcp/127.0.0.1:{port}"])
        with Link(cfg) as link:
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
    return lat, result["rejections"]


def summary(lat: np.ndarray, n: int, rate: float, what: str, rejections: dict) -> dict:
    """The figures of one kind of link."""
    return {
        "what": what,
        "messages": int(n),
        "rate_hz": rate,
        "received": len(lat),
        "lost": int(n - len(lat)),
        "p50_ms": round(float(np.percentile(lat, 50)), 3),
        "p99_ms": round(float(np.percentile(lat, 99)), 3),
        "max_ms": round(float(lat.max()), 3),
        "target_p99_ms": 2.0,
        "rejections": rejections,
        "date": time.strftime("%Y-%m-%d"),
        "machine": {"cpu": platform.machine(), "python": platform.python_version()},
        # Other work on the machine skews the tail: record how busy it was.
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


WHAT = "Command publish (express, REAL_TIME) -> CommandValidator.accept in another process"


def measure(n: int, rate: float, rounds: int = 2) -> tuple[dict, dict]:
    """Alternating rounds of tcp and tls, ``n`` commands per kind in all; (tcp, tls) figures."""
    import tempfile

    from wire.keystore import init_keys

    per = max(1, n // rounds)
    lat: dict[str, list[np.ndarray]] = {"tcp": [], "tls": []}
    rej: dict[str, dict] = {"tcp": {}, "tls": {}}
    with tempfile.TemporaryDirectory(prefix="bench-keys-") as tmp:
        keys = str(Path(tmp) / "keys")
        init_keys(Path(keys), [ROBOT_ID])
        for _ in range(rounds):
            for kind, k in (("tcp", None), ("tls", keys)):
                got, r = latencies(per, rate, k)
                lat[kind].append(got)
                for reason, count in r.items():
                    rej[kind][reason] = rej[kind].get(reason, 0) + count
    tcp = summary(
        np.concatenate(lat["tcp"]), per * rounds, rate, f"{WHAT}, loopback tcp", rej["tcp"]
    )
    tls = summary(
        np.concatenate(lat["tls"]),
        per * rounds,
        rate,
        f"{WHAT}, loopback tls (mutual TLS + zenoh ACL, identity-suffixed keys)",
        rej["tls"],
    )
    tls["tcp_same_run"] = {k: tcp[k] for k in ("p50_ms", "p99_ms", "max_ms")}
    tls["overhead_p50_ms"] = round(tls["p50_ms"] - tcp["p50_ms"], 3)
    tls["overhead_p99_ms"] = round(tls["p99_ms"] - tcp["p99_ms"], 3)
    tls["target_overhead_p99_ms"] = 0.3
    tls["rounds"] = rounds
    tls["note"] = "rounds alternate tcp and tls; load_avg_1min says how busy the 2 cores were"
    return tcp, tls


def main() -> None:
    """CLI entry: measure (or run the child) and merge into results.json."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--keys", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.port, args.n, args.keys)
        return
    tcp, tls = measure(args.n, args.rate, args.rounds)
    print(json.dumps({"transport": tcp, "transport_tls": tls}, indent=2))
    store("transport", tcp)
    store("transport_tls", tls)


if __name__ == "__main__":
    main()
