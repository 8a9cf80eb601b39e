"""What the Foxglove view costs the recorder's thread: converting and encoding one record.

    python benchmarks/bench_foxglove_view.py [--n 2000] [--no-save]

Times ``FoxgloveView.convert`` plus ``encode()`` of every message it returns, for an onboard
State record (two JointStates and the body frames from forward kinematics) and a mocap record
(world -> trunk, pose, trajectory every 0.5 s), and the share of one core this takes at the
onboard's default rates (State 50 Hz, mocap 100 Hz). Writes ``foxglove_view`` into
benchmarks/results.json. The work runs on the recorder's thread, never the control loop's, but it
shares the interpreter lock with it: the share is what the loop can lose at most.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import merge, stats_us
from hal.robot import load_robot
from onboard.foxglove_view import make_view

STATE_HZ, MOCAP_HZ = 50.0, 100.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args()
    view = make_view(load_robot("salamander"), required=True)
    assert view is not None
    state = {"measured": [0.1] * 19, "applied": [0.1] * 19, "mode": "WALK"}
    out = {}
    for name, channel, make in (
        ("state", "/state", lambda i: state),
        (
            "mocap",
            "/mocap",
            lambda i: {"x": i * 1e-3, "y": 0.0, "z": 0.1, "quaternion": [1.0, 0.0, 0.0, 0.0]},
        ),
    ):
        samples = []
        for i in range(a.n):
            rec = make(i)
            t0 = time.perf_counter_ns()
            for _topic, msg in view.convert(channel, i * 10_000_000, rec):
                msg.encode()
            samples.append(time.perf_counter_ns() - t0)
        out[name] = stats_us(samples)
    share = (out["state"]["median_us"] * STATE_HZ + out["mocap"]["median_us"] * MOCAP_HZ) / 1e6
    result = {
        "per_record": out,
        "core_share_at_default_rates": round(share, 4),
        "rates_hz": {"state": STATE_HZ, "mocap": MOCAP_HZ},
        "note": "shared 2-core machine (other sessions running)",
        "command": "python benchmarks/bench_foxglove_view.py",
    }
    print(json.dumps(result, indent=2))
    if not a.no_save:
        merge("foxglove_view", result)


if __name__ == "__main__":
    main()
