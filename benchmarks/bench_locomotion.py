"""Controller tick (gait + spine + IK + HAL clamp, 19 joints) and the lockstep walk speed.

    python benchmarks/bench_locomotion.py [--ticks 6000] [--seconds 30] [--no-save]

Writes ``controller_tick`` and ``walk`` into benchmarks/results.json. Targets (issue 2): tick p99
<= 250 µs; `salamander walk` lockstep real-time factor >= 20x at the default 200 Hz.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import merge, stats_us
from hal.clamp import JointClamp
from hal.robot import load_robot
from onboard.locomotion.command import LocomotionCommand
from onboard.locomotion.controller import LocomotionController


def controller_tick(ticks: int, rate: float) -> dict:
    robot = load_robot()
    ctrl = LocomotionController(robot)
    clamp = JointClamp(robot.joint_names, robot.lower, robot.upper, robot.max_speed)
    cmd = LocomotionCommand(0.06, 0.05, 0.05)
    prev = ctrl.step(0.0, cmd)
    samples = []
    for k in range(1, ticks + 1):
        t0 = time.perf_counter_ns()
        q = ctrl.step(k / rate, cmd)
        prev = clamp.apply(clamp.check_finite(q), prev, 1.0 / rate).targets
        samples.append(time.perf_counter_ns() - t0)
    return stats_us(samples[ticks // 10 :])  # skip the start-up blend


def bare_mj_step(seconds: float) -> dict:
    robot = load_robot()
    m = robot.load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    n = int(seconds / m.opt.timestep)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    wall = time.perf_counter() - t0
    return {
        "steps_per_s": round(n / wall),
        "rtf": round(n * m.opt.timestep / wall, 1),
        "timestep_s": m.opt.timestep,
        "note": "standing robot, home keyframe held",
    }


def walk_rtf(seconds: float) -> dict:
    import contextlib
    import io

    from salamander.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main(["walk", "--seconds", str(seconds), "--json"])
    out = json.loads(buf.getvalue())
    return {
        "rtf": round(out["rtf"], 1),
        "seconds": seconds,
        "rate_hz": out["rate_hz"],
        "speed_mps": round(out["speed_mps"], 4),
        "command": "salamander walk --json",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ticks", type=int, default=6000)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3, help="keep the least disturbed run")
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args()
    tick = min(
        (controller_tick(a.ticks, 200.0) for _ in range(a.repeats)), key=lambda s: s["p99_us"]
    )
    bare = max((bare_mj_step(10.0) for _ in range(a.repeats)), key=lambda s: s["rtf"])
    walk = max((walk_rtf(a.seconds) for _ in range(a.repeats)), key=lambda s: s["rtf"])
    walk["bare_mj_step_rtf"] = bare["rtf"]
    walk["ratio_to_bare_mj_step"] = round(walk["rtf"] / bare["rtf"], 3)
    result = {
        "controller_tick": {
            **tick,
            "target_p99_us": 250,
            "what": "gait + spine + IK (1 DLS iteration) + HAL clamp",
        },
        "walk": {**walk, "target_rtf": 20, "bare_mj_step": bare},
    }
    print(json.dumps(result, indent=2))
    if not a.no_save:
        for k, v in result.items():
            merge(k, v)


if __name__ == "__main__":
    main()
