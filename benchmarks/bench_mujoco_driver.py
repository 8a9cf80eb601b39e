"""Benchmark the ``mujoco`` driver: bare ``mj_step`` throughput vs lockstep write+read ticks.

Run: ``python benchmarks/bench_mujoco_driver.py [--ticks N]``. Prints one JSON object and merges
it into ``benchmarks/results.json`` under ``"mujoco_driver"`` (other keys are kept).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from hal.drivers.mujoco import MujocoDriver
from hal.robot import load_robot

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).resolve().parent / "results.json"


def bench_mj_step(steps: int) -> dict[str, float]:
    """Bare mj_step of the scene from the home keyframe, one Python call per step."""
    robot = load_robot()
    model = robot.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(robot.spec.keyframe).id)
    for _ in range(500):  # warm-up
        mujoco.mj_step(model, data)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - t0
    return {
        "timestep_s": float(model.opt.timestep),
        "steps_per_s": steps / wall,
        "step_us": wall / steps * 1e6,
        "realtime_factor": steps * model.opt.timestep / wall,
    }


def bench_lockstep(ticks: int, rate_hz: float, wave: float) -> dict[str, float]:
    """write_targets + read_state per tick in lockstep mode, holding home (+ a spine wave, rad)."""
    drv = MujocoDriver(period=1.0 / rate_hz, mode="lockstep")
    with drv:
        drv.enable()
        home = drv.robot.home_qpos(drv.model)
        spine = [drv.robot.index(n) for n in drv.robot.spec.spine]
        phase = 2 * np.pi * 1.0 * drv.period * np.arange(ticks + 200)
        offsets = wave * np.sin(phase)
        targets = np.tile(home, (ticks + 200, 1))
        targets[:, spine] += offsets[:, None]
        for k in range(200):  # warm-up
            drv.write_targets(targets[k])
            drv.read_state()
        # Time the physics inside each tick too: a moving robot costs more solver iterations
        # than the standing one of the bare benchmark, and that is not driver overhead.
        advance = drv.sim.advance
        physics_ns = [0]

        def timed_advance(nsteps: int) -> None:
            t = time.perf_counter_ns()
            advance(nsteps)
            physics_ns[0] += time.perf_counter_ns() - t

        drv.sim.advance = timed_advance  # type: ignore[method-assign]
        times = np.empty(ticks)
        physics = np.empty(ticks)
        sim0 = drv.sim_time
        t_start = time.perf_counter()
        for k in range(ticks):
            physics_ns[0] = 0
            t0 = time.perf_counter_ns()
            drv.write_targets(targets[200 + k])
            drv.read_state()
            times[k] = time.perf_counter_ns() - t0
            physics[k] = physics_ns[0]
        wall = time.perf_counter() - t_start
        simulated = drv.sim_time - sim0
        substeps = drv.sim.substeps(drv.period)
    us = times / 1e3
    overhead = (times - physics) / 1e3
    return {
        "rate_hz": rate_hz,
        "spine_wave_rad": wave,
        "substeps_per_tick": substeps,
        "ticks_per_s": ticks / wall,
        "tick_us_median": float(np.median(us)),
        "tick_us_p99": float(np.percentile(us, 99)),
        "physics_us_median": float(np.median(physics / 1e3)),
        "driver_overhead_us_median": float(np.median(overhead)),
        "driver_overhead_us_p99": float(np.percentile(overhead, 99)),
        "realtime_factor": simulated / wall,
        "clamped": int(drv.counters.total),
    }


def merge_results(key: str, value: dict) -> None:
    """Read-modify-write the shared results file, keeping other benchmarks' entries."""
    store(key, value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="bare mj_step calls")
    parser.add_argument("--ticks", type=int, default=4000, help="lockstep driver ticks")
    parser.add_argument("--rate", type=float, default=200.0, help="control rate (Hz)")
    parser.add_argument(
        "--wave",
        type=float,
        default=0.0,
        help="spine wave amplitude (rad); 0 holds the standing pose of the bare mj_step run",
    )
    parser.add_argument("--repeats", type=int, default=3, help="runs; the fastest is kept")
    parser.add_argument("--no-save", action="store_true", help="print only")
    args = parser.parse_args()
    # Shared 2-core machines are noisy: keep the least-disturbed of a few repeats.
    step = max(
        (bench_mj_step(args.steps) for _ in range(args.repeats)), key=lambda r: r["steps_per_s"]
    )
    tick = max(
        (bench_lockstep(args.ticks, args.rate, args.wave) for _ in range(args.repeats)),
        key=lambda r: r["ticks_per_s"],
    )
    result = {
        "mj_step": step,
        "lockstep": tick,
        "ratio_ticks_vs_bare_steps": tick["ticks_per_s"]
        * tick["substeps_per_tick"]
        / step["steps_per_s"],
        "command": "python benchmarks/bench_mujoco_driver.py",
        "machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}, "
        f"mujoco {mujoco.__version__}",
        "measured": time.strftime("%Y-%m-%d"),
    }
    print(json.dumps(result, indent=2))
    if not args.no_save:
        merge_results("mujoco_driver", result)


if __name__ == "__main__":
    main()
