"""Codec speed: encode + decode + validate one Command, median / p99 in µs.

Run: ``python benchmarks/bench_codec.py [--n 20000]``. Prints JSON and merges it into
``benchmarks/results.json`` under the key ``codec`` (other keys are kept).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

from wire.protocol import (
    Command,
    CommandValidator,
    Header,
    Sender,
    ValidatorConfig,
    decode,
    encode,
)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).with_name("results.json")


def _percentiles(samples_ns: list[int]) -> dict[str, float]:
    s = sorted(samples_ns)
    return {
        "median_us": round(statistics.median(s) / 1e3, 3),
        "p99_us": round(s[min(len(s) - 1, int(0.99 * len(s)))] / 1e3, 3),
    }


def measure(n: int) -> dict[str, object]:
    """Time each stage separately and the full sender -> validator path."""
    sender = Sender()
    validator = CommandValidator(ValidatorConfig(max_age_s=10.0))
    cmd = Command(0.05, 0.04, 0.1)
    stamp = time.time_ns()
    msg = Command(0.05, 0.04, 0.1, 0, Header(sender.session, 1, stamp))
    buf = encode(msg)
    for _ in range(500):  # warm-up
        decode(encode(msg), Command)
    enc, dec, full = [], [], []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        b = encode(msg)
        t1 = time.perf_counter_ns()
        decode(b, Command)
        t2 = time.perf_counter_ns()
        enc.append(t1 - t0)
        dec.append(t2 - t1)
    for _ in range(n):
        t0 = time.perf_counter_ns()
        validator.accept(sender.seal(cmd, stamp), stamp)
        full.append(time.perf_counter_ns() - t0)
    return {
        "what": "Command: seal (encode with header) + CommandValidator.accept (decode, limits, age, lease, seq)",
        "n": n,
        "bytes": len(buf),
        "encode": _percentiles(enc),
        "decode": _percentiles(dec),
        "encode_decode_validate": _percentiles(full),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "date": time.strftime("%Y-%m-%d"),
        "command": "python benchmarks/bench_codec.py",
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=20_000, help="samples per measurement")
    parser.add_argument("--no-write", action="store_true", help="print only; leave results.json")
    args = parser.parse_args()
    result = measure(args.n)
    print(json.dumps(result, indent=2))
    if not args.no_write:
        store("codec", result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
