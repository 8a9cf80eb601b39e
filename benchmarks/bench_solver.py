"""Benchmark the constraint solver's work: a walking robot against the standing home keyframe.

Every ratio of the speed issue is taken against bare ``mj_step`` of the home keyframe, where the
robot stands still on four settled contacts. A walking robot makes and breaks contacts, so each
physics step costs the solver more. This counts it: a walk's actuator commands are recorded
through the lockstep driver, then replayed on bare ``mj_step`` one physics step at a time,
counting the solver's iterations, the contacts and the constraint rows, beside the home
keyframe stepped as long. Both are timed, interleaved chunk by chunk. The replay also runs at
looser solver tolerances (a cheaper physics model): how many iterations they save and how far
the trunk then ends from the model's own run. ``every_core`` replays the same walk on one thread
per core beside the home keyframe on as many: the bound of the two-core figures of
bench_env.py.

Run: ``python benchmarks/bench_solver.py [--seconds S] [--no-save]``. Merges its result into
benchmarks/results.json under ``"solver"``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import merge, record_walk_ctrls, wall_on_threads
from simulation.lockstep import LockstepRobot
from wire.command import LocomotionCommand

RATE_HZ = 200.0
TOLERANCES = (1e-6, 1e-4)


def _counted(m: mujoco.MjModel, d: mujoco.MjData, ctrls: np.ndarray | None, steps: int) -> dict:
    """Step ``d`` ``steps`` physics steps one at a time (``ctrls``: per tick, None: held), with
    the solver's iterations, contacts and constraint rows per step."""
    per_tick = round(1.0 / RATE_HZ / m.opt.timestep)
    iters = ncon = nefc = 0
    for k in range(steps):
        if ctrls is not None and k % per_tick == 0:
            d.ctrl[:] = ctrls[k // per_tick]
        mujoco.mj_step(m, d)
        iters += int(d.solver_niter[0])
        ncon += d.ncon
        nefc += d.nefc
    return {
        "solver_iterations_per_step": round(iters / steps, 2),
        "contacts_per_step": round(ncon / steps, 2),
        "constraint_rows_per_step": round(nefc / steps, 1),
    }


def _on_threads(m: mujoco.MjModel, datas: list, ctrls: np.ndarray | None, ticks: int) -> float:
    """Wall time of every MjData in ``datas`` stepping ``ticks`` lockstep ticks at once, one
    thread each (mj_step releases the GIL); ``ctrls``: the walk's per tick, None: held."""
    per_tick = round(1.0 / RATE_HZ / m.opt.timestep)

    def run(d: mujoco.MjData) -> None:
        for k in range(ticks):
            if ctrls is not None:
                d.ctrl[:] = ctrls[k]
            mujoco.mj_step(m, d, per_tick)

    return wall_on_threads(run, datas)


def every_core(
    m: mujoco.MjModel, start: mujoco.MjData, ctrls: np.ndarray, key: int, chunks: int
) -> dict:
    """The same walk replayed on one thread per core beside the home keyframe held on as many,
    chunk by chunk: the bound of the speed issue's figures over every core (bench_env's
    ``all_cores``) before any cost but the physics."""
    # The thread count of the training's layout that these figures bound.
    from offboard.training.vec_env import default_threads

    threads = default_threads()
    per_chunk = len(ctrls) // chunks
    walks = [mujoco.MjData(m) for _ in range(threads)]
    homes = [mujoco.MjData(m) for _ in range(threads)]
    for d in walks:
        mujoco.mj_copyData(d, m, start)
    for d in homes:
        mujoco.mj_resetDataKeyframe(m, d, key)
    pairs = []
    for c in range(chunks):
        part = ctrls[c * per_chunk : (c + 1) * per_chunk]
        walking = _on_threads(m, walks, part, per_chunk)
        home = _on_threads(m, homes, None, per_chunk)
        pairs.append(home / walking)
    pairs_a = np.array(pairs)
    return {
        "threads": threads,
        "home_over_walking_us_per_step": round(float(np.median(pairs_a)), 3),
        "home_over_walking_range": [round(float(pairs_a.min()), 3), round(float(pairs_a.max()), 3)],
    }


def solver_work(seconds: float, chunks: int = 20) -> dict:
    """Counts for the walk and the home keyframe, their interleaved timings, and the tolerance
    sweep of the walk."""
    with LockstepRobot(rate_hz=RATE_HZ) as sim:
        ticks = round(seconds * RATE_HZ)
        sim.reset()
        ctrls = record_walk_ctrls(sim, LocomotionCommand(0.06, 0.05, 0.0), ticks)
        sim.reset()
        m = sim.driver.model
        start = mujoco.MjData(m)
        mujoco.mj_copyData(start, m, sim.driver.data)
        home_key = m.key(sim.robot.spec.keyframe).id
        home = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, home, home_key)
        per_tick = round(1.0 / RATE_HZ / m.opt.timestep)
        steps = ticks * per_tick

        walk = mujoco.MjData(m)
        mujoco.mj_copyData(walk, m, start)
        counts = {
            "walking": _counted(m, walk, ctrls, steps),
            "home_keyframe": _counted(m, home, None, steps),
        }
        reference = walk.qpos[:2].copy()

        # Timings, as a lockstep tick calls mj_step: one call per control period.
        mujoco.mj_copyData(walk, m, start)
        mujoco.mj_resetDataKeyframe(m, home, home_key)
        wall: dict[str, list[float]] = {"walking": [], "home_keyframe": []}
        per_chunk = ticks // chunks
        for c in range(chunks):
            t0 = time.perf_counter()
            for k in range(c * per_chunk, (c + 1) * per_chunk):
                walk.ctrl[:] = ctrls[k]
                mujoco.mj_step(m, walk, per_tick)
            wall["walking"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            for _ in range(per_chunk):
                mujoco.mj_step(m, home, per_tick)
            wall["home_keyframe"].append(time.perf_counter() - t0)
        for key, w in wall.items():
            counts[key]["us_per_step"] = round(
                float(np.median(w)) / (per_chunk * per_tick) * 1e6, 2
            )
        # Chunk by chunk, side by side: a change of the host's speed hits both of a pair alike.
        pairs = np.array(wall["home_keyframe"]) / np.array(wall["walking"])
        cores = every_core(m, start, ctrls, home_key, chunks)

        model_tolerance = float(m.opt.tolerance)
        sweep = []
        for tol in TOLERANCES:
            m.opt.tolerance = tol
            d = mujoco.MjData(m)
            mujoco.mj_copyData(d, m, start)
            row = _counted(m, d, ctrls, steps)
            row["tolerance"] = tol
            row["trunk_xy_from_model_tolerance_m"] = float(
                f"{np.linalg.norm(d.qpos[:2] - reference):.2e}"
            )
            sweep.append(row)
        m.opt.tolerance = model_tolerance
    walking, standing = counts["walking"], counts["home_keyframe"]
    return {
        **counts,
        "walk_seconds": seconds,
        "model_tolerance": model_tolerance,
        "walking_over_home_us_per_step": round(walking["us_per_step"] / standing["us_per_step"], 3),
        "home_over_walking_us_per_step": round(float(np.median(pairs)), 3),
        "home_over_walking_range": [round(float(pairs.min()), 3), round(float(pairs.max()), 3)],
        "every_core": cores,
        "looser_tolerances": sweep,
        "what": "a walk's actuator commands (0.06/0.05 m strides) replayed on bare mj_step beside "
        "the home keyframe held, per physics step: Newton iterations, contacts, constraint rows "
        "and wall time (interleaved in chunks, medians; the ratio is the median over the chunk pairs); home_over_walking_us_per_step bounds the ratio to "
        "bare mj_step of the home keyframe of anything that walks this robot like this with the "
        "model's solver settings, before any other cost",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of the walk")
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args()
    result = solver_work(a.seconds)
    print(json.dumps(result, indent=2))
    if not a.no_save:
        merge("solver", result)


if __name__ == "__main__":
    main()
