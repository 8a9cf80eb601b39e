"""Controller tick (gait + spine + IK + HAL clamp, 19 joints) and the lockstep walk speed.

    python benchmarks/bench_locomotion.py [--ticks 6000] [--seconds 30] [--only walk]
        [--note TEXT] [--no-save]

Writes ``controller_tick`` (compiled kernel and pure-Python reference) and ``walk`` into
benchmarks/results.json. ``walk`` compares `salamander walk --json` with bare ``mj_step`` of the
same scene measured in the same run: the home keyframe standing, and the walk's own joint
commands replayed (the physics of walking costs more than that of standing). ``--note`` is
stored with the figures (what else ran on the machine).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import merge, record_walk_ctrls, stats_us
from hal.clamp import JointClamp
from hal.robot import load_robot
from onboard.locomotion.controller import LocomotionController
from wire.command import LocomotionCommand


def controller_tick(ticks: int, rate: float, kernel: str = "auto", clamp_too: bool = True) -> dict:
    robot = load_robot()
    ctrl = LocomotionController(robot, kernel=kernel)
    clamp = JointClamp(robot.joint_names, robot.lower, robot.upper, robot.max_speed)
    cmd = LocomotionCommand(0.06, 0.05, 0.05)
    prev = ctrl.step(0.0, cmd)
    samples = []
    for k in range(1, ticks + 1):
        t0 = time.perf_counter_ns()
        q = ctrl.step(k / rate, cmd)
        if clamp_too:  # the driver's per-write path: a fresh array per write
            sent = np.empty(len(q))
            clamp.limit(q, prev, 1.0 / rate, sent)
            prev = sent
        samples.append(time.perf_counter_ns() - t0)
    return stats_us(samples[ticks // 10 :])  # skip the start-up blend


def bare_mj_step(seconds: float, rate: float = 200.0) -> dict:
    """Bare mj_step of the home keyframe, called as a lockstep tick calls it (one call per
    control period of whole physics steps)."""
    robot = load_robot()
    m = robot.load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    per_call = round(1.0 / rate / m.opt.timestep)
    calls = round(seconds * rate)
    mujoco.mj_step(m, d, per_call)  # warm
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(calls):
        mujoco.mj_step(m, d, per_call)
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    n = calls * per_call
    return {
        "steps_per_s": round(n / wall),
        "rtf": round(n * m.opt.timestep / wall, 1),
        "rtf_cpu": round(n * m.opt.timestep / cpu, 1),
        "timestep_s": m.opt.timestep,
        "note": "standing robot, home keyframe held",
    }


def walking_physics(seconds: float, rate: float = 200.0) -> dict:
    """Bare mj_step of the scene driven by the walk's recorded actuator commands."""

    from simulation.lockstep import LockstepRobot

    with LockstepRobot(rate_hz=rate) as sim:
        sim.reset()
        cmd = LocomotionCommand(0.06, 0.06, 0.0)
        ticks = round(seconds * rate)
        ctrls = record_walk_ctrls(sim, cmd, ticks)
        sim.reset()
        m, d = sim.driver.model, sim.driver.data
        n = round(1.0 / rate / m.opt.timestep)
        t0 = time.perf_counter()
        for k in range(ticks):
            d.ctrl[:] = ctrls[k]
            mujoco.mj_step(m, d, n)
        wall = time.perf_counter() - t0
    return {"rtf": round(seconds / wall, 1), "note": "the walk's actuator commands replayed"}


def interleaved(seconds: float, rate: float = 200.0, tick_by_tick: bool = False) -> dict:
    """`salamander walk`'s loop (its calls of CHUNK_S simulated seconds, margins at the end),
    bare mj_step of the home keyframe and the walk's physics replayed, alternating chunk by
    chunk in one process, so a load change on a shared machine hits all three alike. Real-time
    factors and ratios. ``tick_by_tick``: the walk's reference path (no compiled calls)."""

    from salamander.commands.walk import CHUNK_S, CONTACT_EVERY
    from simulation.lockstep import LockstepRobot, WalkRecorder

    ticks, per_chunk = round(seconds * rate), round(CHUNK_S * rate)
    cmd = LocomotionCommand(0.06, 0.06, 0.0)
    wall = {"walk": 0.0, "bare": 0.0, "walking_physics": 0.0, "walking_physics_islands_on": 0.0}
    # CPU time of this thread beside the wall time: what the code costs when the shared machine
    # takes the core away part of the time (the wall ratio is what a user sees).
    cpu = dict.fromkeys(wall, 0.0)
    clock = time.thread_time
    with LockstepRobot(rate_hz=rate) as sim, LockstepRobot(rate_hz=rate) as replay:
        sim.reset()
        replay.reset()
        rec = WalkRecorder(sim, ticks, CONTACT_EVERY)
        rec.planned = rec.planned and not tick_by_tick
        m = sim.driver.model
        bare = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, bare, 0)
        rm, rd = replay.driver.model, replay.driver.data
        # The same replay with MuJoCo's constraint-island discovery on, which the model turns off
        # (hal/description/salamander/README.md): what that flag saves, side by side.
        island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
        im = copy.copy(rm)
        im.opt.disableflags = rm.opt.disableflags & ~island
        idata = mujoco.MjData(im)
        n = round(1.0 / rate / m.opt.timestep)
        for start in range(0, ticks, per_chunk):
            k_end = min(start + per_chunk, ticks)
            t0, c0 = time.perf_counter(), clock()
            rec.walk(cmd, k_end - start)
            t1, c1 = time.perf_counter(), clock()
            wall["walk"] += t1 - t0
            cpu["walk"] += c1 - c0
            for _ in range(start, k_end):
                mujoco.mj_step(m, bare, n)
            wall["bare"] += time.perf_counter() - t1
            cpu["bare"] += clock() - c1
        t0, c0 = time.perf_counter(), clock()
        rec.stance_margins()
        rec.contact_margins()
        rec.quaternions()
        wall["walk"] += time.perf_counter() - t0
        cpu["walk"] += clock() - c0
        # Replay: record every tick's command first (not timed), then step bare physics on it.
        replay_cmds = record_walk_ctrls(replay, cmd, ticks)
        replay.reset()
        mujoco.mj_copyData(idata, rm, rd)
        replays = (("walking_physics", rm, rd), ("walking_physics_islands_on", im, idata))
        for start in range(0, ticks, per_chunk):
            for key, model, data in replays:
                t0, c0 = time.perf_counter(), clock()
                for k in range(start, min(start + per_chunk, ticks)):
                    data.ctrl[:] = replay_cmds[k]
                    mujoco.mj_step(model, data, n)
                wall[key] += time.perf_counter() - t0
                cpu[key] += clock() - c0
            t1, c1 = time.perf_counter(), clock()
            for _ in range(start, min(start + per_chunk, ticks)):
                mujoco.mj_step(m, bare, n)
            wall["bare"] += time.perf_counter() - t1
            cpu["bare"] += clock() - c1
    bare_rtf = 2 * seconds / wall["bare"]  # bare ran alongside both
    rtf = {k: seconds / v for k, v in wall.items() if k != "bare"}
    return {
        "seconds": seconds,
        "path": "tick by tick" if tick_by_tick else "compiled calls",
        "walk_loop_rtf": round(rtf["walk"], 1),
        "bare_mj_step_rtf": round(bare_rtf, 1),
        "walking_physics_rtf": round(rtf["walking_physics"], 1),
        "ratio_to_bare_mj_step": round(rtf["walk"] / bare_rtf, 3),
        "ratio_to_walking_physics": round(rtf["walk"] / rtf["walking_physics"], 3),
        "walking_physics_to_bare": round(rtf["walking_physics"] / bare_rtf, 3),
        "walk_tick_us": round(wall["walk"] / ticks * 1e6, 1),
        "walking_physics_tick_us": round(wall["walking_physics"] / ticks * 1e6, 1),
        "walking_physics_islands_on_tick_us": round(
            wall["walking_physics_islands_on"] / ticks * 1e6, 1
        ),
        "islands_on_same_states": bool(
            np.array_equal(idata.qpos, rd.qpos) and np.array_equal(idata.qvel, rd.qvel)
        ),
        # bare stepped twice the simulated time (beside the walk and beside the replay)
        "cpu_time_ratio_to_bare_mj_step": round(cpu["bare"] / (2 * cpu["walk"]), 3),
        "walk_tick_cpu_us": round(cpu["walk"] / ticks * 1e6, 1),
        "bare_tick_cpu_us": round(cpu["bare"] / 2 / ticks * 1e6, 1),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "what": "salamander walk's loop (its 1 s calls + margins) vs bare mj_step, interleaved "
        "call by call; walking_physics: the walk's actuator commands replayed on bare mj_step "
        "(walking_physics_islands_on: the same with constraint islands on, which the model "
        "turns off)",
    }


def walk_rtf(seconds: float) -> dict:
    """`salamander walk --seconds S --json` run as its own process, as a user runs it."""
    import os
    import subprocess

    root = str(Path(__file__).resolve().parent.parent)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])),
    }
    cmd = [sys.executable, "-m", "salamander", "walk", "--seconds", f"{seconds:g}", "--json"]
    out = json.loads(
        subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    )
    return {
        "rtf": round(out["rtf"], 1),
        "rtf_cpu": round(out["rtf_cpu"], 1),
        "seconds": seconds,
        "rate_hz": out["rate_hz"],
        "speed_mps": round(out["speed_mps"], 4),
        "command": f"salamander walk --seconds {seconds:g} --json (its own process)",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ticks", type=int, default=6000)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3, help="keep the least disturbed run")
    ap.add_argument("--only", choices=("controller_tick", "walk"), help="one benchmark only")
    ap.add_argument("--note", default="", help="stored with the walk figures (machine load)")
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args()
    result = {}
    if a.only in (None, "controller_tick"):
        result["controller_tick"] = tick_benchmark(a)
    if a.only in (None, "walk"):
        result["walk"] = walk_benchmark(a)
    print(json.dumps(result, indent=2))
    if not a.no_save:
        for k, v in result.items():
            merge(k, v)


def tick_benchmark(a: argparse.Namespace) -> dict:
    """The controller tick, compiled and pure Python, with and without the clamp."""

    def least_disturbed(kernel: str, clamp_too: bool = True) -> dict:
        runs = (controller_tick(a.ticks, 200.0, kernel, clamp_too) for _ in range(a.repeats))
        return min(runs, key=lambda s: s["p99_us"])

    compiled, python = least_disturbed("compiled"), least_disturbed("python")
    alone = {
        "compiled": least_disturbed("compiled", False),
        "python": least_disturbed("python", False),
    }
    return {
        **compiled,
        "python_reference": python,
        "controller_only": alone,
        "target_p99_us": 30,
        "what": "gait + spine + IK (1 DLS iteration) + HAL clamp; compiled kernel (numba), "
        "python_reference: the same tick in pure Python; controller_only: without the clamp",
    }


def walk_benchmark(a: argparse.Namespace) -> dict:
    """The CLI walk and its loop in process, each against bare mj_step in the same run."""
    # Interleaved (bare, CLI walk, walking physics, bare again), so a load change on the shared
    # machine hits both sides of each ratio alike; the bare figure of a run is the mean of the
    # two around it.
    runs = []
    before = bare_mj_step(a.seconds)
    bare_rtfs = [before["rtf"]]
    for _ in range(a.repeats):
        w = walk_rtf(a.seconds)
        p = walking_physics(10.0)
        after = bare_mj_step(a.seconds)
        bare_rtfs.append(after["rtf"])
        bare_rtf = round((before["rtf"] + after["rtf"]) / 2, 1)
        bare_cpu = round((before["rtf_cpu"] + after["rtf_cpu"]) / 2, 1)
        runs.append(
            {
                **w,
                "bare_mj_step_rtf": bare_rtf,
                "ratio_to_bare_mj_step": round(w["rtf"] / bare_rtf, 3),
                "bare_mj_step_rtf_cpu": bare_cpu,
                "cpu_time_ratio_to_bare_mj_step": round(w["rtf_cpu"] / bare_cpu, 3),
                "walking_physics_rtf": p["rtf"],
                "ratio_to_walking_physics": round(w["rtf"] / p["rtf"], 3),
                "load_avg_1min": round(os.getloadavg()[0], 2),
            }
        )
        before = after
    # The interleaved run `--repeats` times: the shared machine's load swings within minutes, so
    # the headline is the median run (by its wall ratio) and every run's ratios are kept.
    mixed_runs = sorted(
        (interleaved(a.seconds) for _ in range(a.repeats)),
        key=lambda r: r["ratio_to_bare_mj_step"],
    )
    mixed = {
        **mixed_runs[len(mixed_runs) // 2],
        "interleaved_runs": [
            {
                k: r[k]
                for k in (
                    "ratio_to_bare_mj_step",
                    "cpu_time_ratio_to_bare_mj_step",
                    "walk_tick_us",
                    "walking_physics_to_bare",
                    "load_avg_1min",
                )
            }
            for r in mixed_runs
        ],
    }
    ratios = [r["ratio_to_bare_mj_step"] for r in runs]
    cpu_ratios = [r["cpu_time_ratio_to_bare_mj_step"] for r in runs]
    reference = interleaved(a.seconds, tick_by_tick=True)
    return {
        # The interleaved figures are the headline: the separate runs below each met their own
        # share of the load on the shared machine.
        **mixed,
        "target_ratio_to_bare_mj_step": 0.5,
        "cli_runs": runs,
        "cli_ratio_median": round(float(np.median(ratios)), 3),
        "cli_ratio_range": [min(ratios), max(ratios)],
        # CPU time of the walking thread against bare mj_step's: what the walk costs, when the
        # shared machine takes the core away part of the time (the wall ratio is the target).
        "cli_cpu_time_ratio_median": round(float(np.median(cpu_ratios)), 3),
        "cli_cpu_time_ratio_range": [min(cpu_ratios), max(cpu_ratios)],
        # The least disturbed of each side (fastest CLI walk over fastest bare mj_step of the
        # run): on a loaded machine, the closest the wall clock gets to the uncontended ratio.
        "cli_best_to_best_ratio": round(max(r["rtf"] for r in runs) / max(bare_rtfs), 3),
        "tick_by_tick_reference": {
            k: reference[k] for k in ("ratio_to_bare_mj_step", "walk_tick_us", "load_avg_1min")
        },
        "note": a.note,
        "command": "salamander walk --json (cli_runs); its loop in-process (interleaved); "
        "tick_by_tick_reference: the walk's per-tick fallback path, interleaved likewise",
    }


if __name__ == "__main__":
    main()
