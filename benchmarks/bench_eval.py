"""Closed-loop `salamander eval` speed: simulated seconds per wall second, per controller.

    python benchmarks/bench_eval.py [--paths straight sine] [--no-save]

Writes ``eval`` into benchmarks/results.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import merge
from offboard.evaluation import evaluate
from offboard.simulated_config import load_simulated_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--paths", nargs="+", default=["straight", "sine"])
    ap.add_argument("--controllers", nargs="+", default=["pi", "pure-pursuit"])
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args()
    cfg = load_simulated_config()
    rows = {}
    for path in a.paths:
        for ctrl in a.controllers:
            res = evaluate(path, ctrl, cfg)
            rows[f"{ctrl}/{path}"] = {
                "sim_s_per_wall_s": round(res.extra["sim_per_wall"], 1),
                "simulated_s": round(res.metrics.duration_s, 1),
                "wall_s": round(res.wall_s, 2),
                "completed": res.metrics.completed,
                "rms_cross_track_m": round(res.metrics.rms_cross_track_m, 4),
            }
    out = {
        "runs": rows,
        "command": "salamander eval --path P --controller C --json",
        "rate_hz": 200,
        "control_period_s": cfg.loop.control_period_s,
    }
    print(json.dumps(out, indent=2))
    if not a.no_save:
        merge("eval", out)


if __name__ == "__main__":
    main()
