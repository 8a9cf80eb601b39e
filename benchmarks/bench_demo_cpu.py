"""CPU share of each process during `salamander demo` (onboard at 200 Hz in real time, offboard).

Runs the demo as a child process; the demo reads ``/proc/<pid>/stat`` (utime + stime) of its two
children while the offboard walks the path and reports CPU seconds per wall second (1.0 = one
core busy). Prints JSON and merges it into ``benchmarks/results.json`` under ``demo_cpu``.

    python benchmarks/bench_demo_cpu.py [--path straight|sine|FILE.csv] [--length M] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).resolve().parent / "results.json"


def main() -> None:
    """Run one demo and record its CPU shares."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--path", default=None, help="path spec (default: a straight CSV of --length)")
    p.add_argument("--length", type=float, default=1.0, help="straight test path length, m")
    p.add_argument("--controller", default="pure-pursuit")
    p.add_argument("--no-write", action="store_true", help="print only; leave results.json")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = a.path
        if path is None:
            path = str(Path(tmp) / "straight.csv")
            Path(path).write_text(f"x,y\n0,0\n{a.length},0\n")
        t0 = time.perf_counter()
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "salamander",
                "demo",
                "--path",
                path,
                "--controller",
                a.controller,
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=3600,
            check=False,
        )
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"demo failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    demo = json.loads(proc.stdout.strip().splitlines()[-1])
    result = {
        "command": "python benchmarks/bench_demo_cpu.py",
        "date": time.strftime("%Y-%m-%d"),
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "what": "CPU seconds per wall second of each demo process while the path runs "
        "(/proc/<pid>/stat utime+stime); 1.0 = one core",
        "path": a.path or f"straight CSV {a.length} m",
        "controller": a.controller,
        "walk_s": demo["duration_s"],
        "demo_wall_s": round(wall, 2),
        "cpu_share": {k: round(v, 4) for k, v in demo["cpu_share"].items() if v is not None},
        "onboard_period_p99_ms": round(demo["onboard"]["period_p99_s"] * 1e3, 3),
        "onboard_overruns": demo["onboard"]["overruns"],
        "completed": demo["completed"],
    }
    print(json.dumps(result, indent=2))
    if not a.no_write:
        store("demo_cpu", result)


if __name__ == "__main__":
    main()
