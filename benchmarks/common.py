"""Helpers shared by the benchmark scripts: percentiles and the committed results file."""

from __future__ import annotations

import json
import os
import platform
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results.json"


def stats_us(samples_ns: list[int] | np.ndarray) -> dict[str, float]:
    """Median, p99 and max of durations given in ns, in µs."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {
        "median_us": round(float(np.median(a)), 1),
        "p99_us": round(float(np.percentile(a, 99)), 1),
        "max_us": round(float(a.max()), 1),
        "n": int(a.size),
    }


def wall_on_threads(run: Callable[[Any], None], items: list[Any]) -> float:
    """Wall time of ``run(item)`` for every item at once, one thread each (for work that
    releases the GIL, as mj_step does)."""
    workers = [threading.Thread(target=run, args=(item,)) for item in items]
    t0 = time.perf_counter()
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    return time.perf_counter() - t0


def record_walk_ctrls(sim: Any, cmd: Any, ticks: int) -> np.ndarray:
    """The actuator commands a LockstepRobot ``sim`` sends walking ``cmd`` for ``ticks`` control
    ticks from where it stands, one row per tick: a walk to replay on bare ``mj_step``."""
    ctrls = np.empty((ticks, sim.driver.model.nu))
    for k in range(ticks):
        sim.tick(cmd)
        ctrls[k] = sim.driver.data.ctrl
    return ctrls


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    return {
        "cpu": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def store(key: str, value: Any, path: Path = RESULTS) -> None:
    """Write ``value`` under ``key`` in the results file, keeping the other scripts' keys."""
    data = json.loads(path.read_text()) if path.exists() else {}
    data[key] = value
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)  # atomic: two scripts never leave a half-written file


def merge(key: str, value: dict[str, Any], path: Path = RESULTS) -> None:
    """Like :func:`store`, stamping the date and the machine the figures were measured on."""
    store(key, {**value, "date": time.strftime("%Y-%m-%d"), "machine": machine()}, path)
