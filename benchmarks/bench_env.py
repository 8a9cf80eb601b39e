"""Benchmark the training env: env steps per second vs bare ``mj_step`` of the same simulated time.

One env step is one high-level control period (0.1 s): 20 onboard controller ticks at 200 Hz on
the MuJoCo driver, the mocap mock, the path tracker and the reward. Run:
``python benchmarks/bench_env.py [--steps N] [--note TEXT]``. Measures one env alone, env
processes, the training's worker processes (``WorkerVecEnv``, one per core) and the in-process
batched env on one and on every core's thread, each against bare ``mj_step`` of the home
keyframe for the same simulated time on the same threads or processes, alternating in chunks.
``all_cores`` is the training's in-process layout over every core (two envs per core, one
thread per core), with the same envs in worker processes beside it; the others are listed too.
Merges its result into benchmarks/results.json under ``"env"`` (other keys are kept); ``--note``
stores what else ran on the machine.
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

from offboard.simulated_config import load_simulated_config
from offboard.training.env import SalamanderPathEnv
from offboard.training.randomization import SHIPPED

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store, wall_on_threads

RESULTS = Path(__file__).resolve().parent / "results.json"


def bare_mj_step(sim_seconds: float) -> dict[str, float]:
    """Wall time of bare mj_step calls covering ``sim_seconds`` of the same scene."""
    from hal.robot import load_robot

    robot = load_robot()
    model = robot.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(robot.spec.keyframe).id)
    n = round(sim_seconds / model.opt.timestep)
    for _ in range(200):
        mujoco.mj_step(model, data)
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(n):
        mujoco.mj_step(model, data)
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    return {"timestep_s": float(model.opt.timestep), "steps": n, "wall_s": wall, "cpu_s": cpu}


def bench_env(steps: int, integral: bool, chunks: int = 10) -> dict[str, float]:
    """Env steps per second with random actions (resets included), shipped randomization,
    against bare mj_step of the same simulated time, alternating in chunks so a load change
    hits both alike."""
    env = SalamanderPathEnv(load_simulated_config(), integral=integral, randomize=SHIPPED, seed=0)
    period = env.cfg.loop.control_period_s
    rng = np.random.default_rng(0)
    per_chunk = max(1, steps // chunks)
    wall = bare_wall = cpu = bare_cpu = 0.0
    # Time inside the driver's compiled period calls (the physics, its clamps and the trunk
    # reads): what is left of an env step without the Python around it.
    core = env.sim.driver.sim
    in_calls = [0.0]
    run_clamped = core.run_clamped

    def timed_run_clamped(*a, **k):
        t = time.perf_counter()
        try:
            return run_clamped(*a, **k)
        finally:
            in_calls[0] += time.perf_counter() - t

    core.run_clamped = timed_run_clamped
    timestep = 0.0
    try:
        env.reset(seed=0)
        resets = 0
        in_calls[0] = 0.0
        for _ in range(chunks):
            # The actions are drawn before the clock starts: the policy's cost is not the env's.
            actions = np.clip(rng.normal((0.8, 0.8, 0.0), 0.3, (per_chunk, 3)), -1, 1)
            actions = actions.astype(np.float32)
            t0, c0 = time.perf_counter(), time.thread_time()
            for a in actions:
                _o, _r, term, trunc, _i = env.step(a)
                if term or trunc:
                    env.reset()
                    resets += 1
            wall += time.perf_counter() - t0
            cpu += time.thread_time() - c0
            bare = bare_mj_step(per_chunk * period)
            bare_wall += bare["wall_s"]
            bare_cpu += bare["cpu_s"]
            timestep = bare["timestep_s"]
    finally:
        env.close()
    n = chunks * per_chunk
    return {
        "steps": n,
        "resets": resets,
        "wall_s": wall,
        "bare_wall_s": bare_wall,
        "cpu_s": cpu,
        "bare_cpu_s": bare_cpu,
        "timestep_s": timestep,
        "steps_per_s": n / wall,
        "step_ms": wall / n * 1e3,
        "period_calls_s": in_calls[0],
    }


def _bare_rate(sim_seconds: float) -> float:
    """Simulated seconds per wall second of bare mj_step (one process)."""
    r = bare_mj_step(sim_seconds)
    return r["steps"] * r["timestep_s"] / r["wall_s"]


def bench_vec_env(steps: int, n_envs: int, sim_seconds_bare: float) -> dict[str, float]:
    """The training's vectorised env (n env processes, updates overlapped) against bare mj_step
    run in n processes at the same time on the same cores."""
    from concurrent.futures import ProcessPoolExecutor

    from stable_baselines3.common.vec_env import SubprocVecEnv

    from offboard.training.overlap import OverlappedVecEnv
    from offboard.training.train import TrainOptions, _make_env

    cfg = load_simulated_config()
    opts = TrainOptions(envs=n_envs)
    venv = OverlappedVecEnv(SubprocVecEnv([_make_env(cfg, opts, r) for r in range(n_envs)]))
    rng = np.random.default_rng(0)
    try:
        venv.reset()
        rounds = max(1, steps // n_envs)
        t0 = time.perf_counter()
        for _ in range(rounds):
            a = np.clip(rng.normal((0.8, 0.8, 0.0), 0.3, (n_envs, 3)), -1, 1).astype(np.float32)
            venv.step(a)
        wall = time.perf_counter() - t0
    finally:
        venv.close()
    with ProcessPoolExecutor(n_envs) as pool:
        bare = sum(pool.map(_bare_rate, [sim_seconds_bare] * n_envs))
    period = cfg.loop.control_period_s
    env_rate = rounds * n_envs / wall
    return {
        "envs": n_envs,
        "env_steps_per_s": round(env_rate, 1),
        "bare_mj_step_env_steps_per_s_on_those_cores": round(bare / period, 1),
        "ratio_to_bare_mj_step": round(env_rate * period / bare, 3),
    }


def _bare_threads(threads: int, sim_seconds: float) -> float:
    """Simulated seconds per wall second of bare mj_step of the home keyframe, one MjData per
    thread stepping at the same time (mj_step releases the GIL): what those cores allow."""
    from hal.robot import load_robot

    robot = load_robot()
    model = robot.load_model()
    datas = [mujoco.MjData(model) for _ in range(threads)]
    key = model.key(robot.spec.keyframe).id
    for d in datas:
        mujoco.mj_resetDataKeyframe(model, d, key)
    n = round(sim_seconds / model.opt.timestep)

    def run(d) -> None:
        for _ in range(n // 2):
            mujoco.mj_step(model, d, 2)  # two substeps per call, as one lockstep tick

    return threads * (n // 2) * 2 * float(model.opt.timestep) / wall_on_threads(run, datas)


def bench_batched(steps: int, n_envs: int, threads: int, chunks: int = 10) -> dict:
    """BatchedPathVecEnv (n envs in this process, one thread per core) against bare mj_step on
    the same threads, alternating in chunks so a load change hits both alike."""
    from offboard.training.vec_env import BatchedPathVecEnv

    cfg = load_simulated_config()
    period = cfg.loop.control_period_s
    venv = BatchedPathVecEnv(
        [lambda r=r: SalamanderPathEnv(cfg, True, SHIPPED, r) for r in range(n_envs)], threads
    )
    rng = np.random.default_rng(0)
    rounds = max(1, steps // n_envs // chunks)
    env_wall, bare_rates = 0.0, []
    # Each lane's wall and CPU time per round (the lanes look the method up on the instance):
    # how evenly the lanes share a round, and how long they wait for the GIL.
    lane_times: dict[int, tuple[float, float]] = {}
    walk = venv._walk

    def timed_walk(lo: int, hi: int) -> None:
        t, c = time.perf_counter(), time.thread_time()
        walk(lo, hi)
        lane_times[lo] = (time.perf_counter() - t, time.thread_time() - c)

    venv._walk = timed_walk
    lane_wall, lane_cpu, round_max = [], [], []
    try:
        venv.reset()
        for _ in range(chunks):
            a = rng.normal((0.8, 0.8, 0.0), 0.3, (rounds, n_envs, 3))
            actions = np.clip(a, -1, 1).astype(np.float32)
            t0 = time.perf_counter()
            for a in actions:
                venv.step(a)
                walls = [w for w, _ in lane_times.values()]
                lane_wall.append(np.mean(walls))
                lane_cpu.append(np.mean([c for _, c in lane_times.values()]))
                round_max.append(max(walls))
            env_wall += time.perf_counter() - t0
            bare_rates.append(_bare_threads(threads, rounds * n_envs * period / threads))
    finally:
        venv.close()
    env_rate = chunks * rounds * n_envs / env_wall
    bare = float(np.mean(bare_rates)) / period
    return {
        "envs": n_envs,
        "threads": threads,
        "env_steps_per_s": round(env_rate, 1),
        "bare_mj_step_env_steps_per_s_on_those_threads": round(bare, 1),
        "ratio_to_bare_mj_step": round(env_rate / bare, 3),
        # A round lasts as long as its slowest lane: the mean lane over the slowest one.
        "lane_balance": round(float(np.sum(lane_wall) / np.sum(round_max)), 3),
        "lane_gil_wait_ms_per_round": round(float(np.mean(lane_wall) - np.mean(lane_cpu)) * 1e3, 3),
        "round_ms": round(env_wall / (chunks * rounds) * 1e3, 3),
        "slowest_lane_ms": round(float(np.mean(round_max)) * 1e3, 3),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def bench_workers(steps: int, n_envs: int, workers: int, chunks: int = 6) -> dict:
    """WorkerVecEnv (n envs over one worker process per core, each a one-thread batched lane)
    against bare mj_step of the home keyframe in as many processes at once, alternating in
    chunks so a load change hits both alike."""
    from concurrent.futures import ProcessPoolExecutor

    from offboard.training.vec_env import WorkerVecEnv

    cfg = load_simulated_config()
    period = cfg.loop.control_period_s
    venv = WorkerVecEnv(
        [lambda r=r: SalamanderPathEnv(cfg, True, SHIPPED, r) for r in range(n_envs)], workers
    )
    rng = np.random.default_rng(0)
    rounds = max(1, steps // n_envs // chunks)
    env_wall, bare_rates = 0.0, []
    try:
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_bare_rate, [0.2] * workers))  # start the bare processes first
            venv.reset()
            for _ in range(chunks):
                t0 = time.perf_counter()
                for _ in range(rounds):
                    a = rng.normal((0.8, 0.8, 0.0), 0.3, (n_envs, 3))
                    venv.step(np.clip(a, -1, 1).astype(np.float32))
                env_wall += time.perf_counter() - t0
                bare_s = rounds * n_envs * period / workers  # the same simulated time per core
                bare_rates.append(sum(pool.map(_bare_rate, [bare_s] * workers)))
    finally:
        venv.close()
    env_rate = chunks * rounds * n_envs / env_wall
    bare = float(np.median(bare_rates)) / period
    return {
        "envs": n_envs,
        "worker_processes": workers,
        "env_steps_per_s": round(env_rate, 1),
        "bare_mj_step_env_steps_per_s_on_those_cores": round(bare, 1),
        "ratio_to_bare_mj_step": round(env_rate / bare, 3),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def main() -> int:
    """Measure, print and merge into results.json."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--envs", type=int, default=None, help="vectorised env size (default: cores)")
    ap.add_argument("--note", default="", help="what else ran on the machine, stored with it")
    args = ap.parse_args()
    from offboard.training.train import default_envs
    from offboard.training.vec_env import default_threads, default_vec_envs

    n_envs = default_envs() if args.envs is None else args.envs
    period = load_simulated_config().loop.control_period_s
    load_before = round(os.getloadavg()[0], 2)
    env = bench_env(args.steps, integral=True)
    threads = default_threads()
    # The figure over every core is declared, not picked after measuring: the training's
    # in-process default (two envs per core, one thread per core). Beside it, larger lanes: each
    # lane's thread hand-off and the GIL held by the high-level step spread over more robots.
    declared = (default_vec_envs(), threads)
    layouts = [
        (1, 1),
        (2, 1),
        (threads, threads),
        declared,
        (4 * threads, threads),
        (8 * threads, threads),
    ]
    in_one_process = [bench_batched(args.steps, n, t) for n, t in dict.fromkeys(layouts)]
    workers = [
        bench_workers(args.steps, n, w) for n, w in dict.fromkeys(((threads, threads), declared))
    ]
    layout = f"{declared[0]} envs on {declared[1]} threads in one process"
    chosen = next(r for r in in_one_process if (r["envs"], r["threads"]) == declared)
    workers_declared = next(r for r in workers if (r["envs"], r["worker_processes"]) == declared)
    out = {
        "command": "python benchmarks/bench_env.py"
        + (f" --steps {args.steps}" if args.steps != 2000 else ""),
        "date": time.strftime("%Y-%m-%d"),
        "machine": {
            "cpu": platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "what": "SalamanderPathEnv (sac-ic observation, shipped randomization, random forward "
        "actions, resets included); one step = one 0.1 s control period; each figure against "
        "bare mj_step of the home keyframe for the same simulated time on the same threads or "
        "processes, alternating in chunks",
        "env_steps_per_s": round(env["steps_per_s"], 1),
        "env_step_ms": round(env["step_ms"], 3),
        "sim_seconds_per_wall_second": round(env["steps_per_s"] * period, 1),
        "bare_mj_step_same_sim_time_ms_per_env_step": round(
            env["bare_wall_s"] / env["steps"] * 1e3, 3
        ),
        "ratio_env_to_bare_mj_step": round(env["wall_s"] / env["bare_wall_s"], 2),
        "mj_timestep_s": env["timestep_s"],
        "resets": env["resets"],
        "ratio_to_bare_mj_step": round(env["bare_wall_s"] / env["wall_s"], 3),
        # The driver's compiled period calls alone against bare mj_step: the ratio one env
        # would reach with no Python at all around its physics.
        "period_calls_ms_per_env_step": round(env["period_calls_s"] / env["steps"] * 1e3, 3),
        "ratio_of_period_calls_alone_to_bare_mj_step": round(
            env["bare_wall_s"] / env["period_calls_s"], 3
        ),
        # The same from this thread's CPU time: what the cores' sharing does not change.
        "ratio_to_bare_mj_step_cpu_time": round(env["bare_cpu_s"] / env["cpu_s"], 3),
        "env_step_cpu_ms": round(env["cpu_s"] / env["steps"] * 1e3, 3),
        "bare_mj_step_same_sim_time_cpu_ms_per_env_step": round(
            env["bare_cpu_s"] / env["steps"] * 1e3, 3
        ),
        "in_one_process": in_one_process,
        "all_cores": {
            "cores": threads,
            "layout": layout,
            "ratio_to_bare_mj_step": chosen["ratio_to_bare_mj_step"],
            "env_steps_per_s": chosen["env_steps_per_s"],
            # docs/training.md's layout for many envs, the same envs in one lane per core (the
            # first in the learner's process), against bare mj_step in as many processes.
            "worker_processes": {
                "layout": f"{declared[0]} envs in {declared[1]} lanes, all but the first in "
                "worker processes",
                "ratio_to_bare_mj_step": workers_declared["ratio_to_bare_mj_step"],
                "env_steps_per_s": workers_declared["env_steps_per_s"],
            },
        },
        "vectorised": bench_vec_env(args.steps, n_envs, args.steps * period),
        "worker_processes": workers,
        "load_avg_1min_before": load_before,
        "note": args.note,
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(out, indent=2))
    store("env", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
