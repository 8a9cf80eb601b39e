"""Benchmark the path tracker's step with observation version 2 against version 3 (which adds a
local projection of the pose onto the path for the cross-track integral), interleaved in chunks.

Fake poses walk the sine path 0.05 m left of it; each chunk times ``--chunk`` steps of one
version with time.perf_counter_ns, alternating versions, so both see the same machine load.
Prints JSON and merges it into benchmarks/results.json under "observation_v3".

    python benchmarks/bench_observation_v3.py [--steps 20000] [--chunk 500] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import merge
from offboard.config import HighLevelConfig
from offboard.geometry import Pose2D
from offboard.observation import ObservationConfig
from offboard.paths import make_path
from offboard.tracker import PathTracker


def poses(path, steps: int, offset: float = 0.05) -> list[Pose2D]:
    """``steps`` poses along ``path``, ``offset`` to its left, heading along it."""
    out = []
    for s in np.linspace(0.0, path.length, steps):
        p, q = path.point_at(s), path.point_at(s + 1e-3)
        yaw = math.atan2(q[1] - p[1], q[0] - p[0])
        out.append(Pose2D(p[0] - offset * math.sin(yaw), p[1] + offset * math.cos(yaw), yaw))
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print and store the medians, p99 and their ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per version (default 20000)")
    ap.add_argument("--chunk", type=int, default=500, help="steps per chunk (default 500)")
    ap.add_argument("--no-write", action="store_true", help="print only, keep results.json")
    args = ap.parse_args(argv)
    path = make_path("sine")
    walk = poses(path, args.chunk)
    base = HighLevelConfig()
    trackers = {
        v: PathTracker(
            path,
            replace(base, observation=ObservationConfig(integral=True, version=v)),
        )
        for v in (2, 3)
    }
    times: dict[int, list[int]] = {2: [], 3: []}
    clock = time.perf_counter_ns
    for _ in range(max(1, args.steps // args.chunk)):
        for v, tracker in trackers.items():
            tracker.reset()
            for pose in walk:
                t0 = clock()
                tracker.step(pose)
                times[v].append(clock() - t0)
    res = {}
    for v, ts in times.items():
        a = np.array(ts) / 1000.0
        res[f"v{v}_median_us"] = round(float(np.median(a)), 2)
        res[f"v{v}_p99_us"] = round(float(np.percentile(a, 99)), 2)
    res["v3_over_v2_median"] = round(res["v3_median_us"] / res["v2_median_us"], 3)
    res["steps_per_version"] = len(times[2])
    res["load_1min"] = round(os.getloadavg()[0], 2)
    res["note"] = (
        "tracker.step on the sine path, 0.05 m off; versions interleaved in chunks; "
        "shared 2-core machine (other jobs running)"
    )
    print(json.dumps(res, indent=2))
    if not args.no_write:
        merge("observation_v3", res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
