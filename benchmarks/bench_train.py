"""Benchmark training: wall time and env steps of `salamander train --algo sac-ic` until the
exported policy first meets the straight-path bar (completed, rms <= 0.05 m, |mean| <= 0.015 m on
`salamander eval --path straight`), checked by the periodic evaluation every ``--eval-every`` steps.

Run: ``python benchmarks/bench_train.py [--steps N] [--eval-every N] [--out DIR]`` (a fresh
training, minutes), or ``--from-run DIR`` to record the state.json of an existing run made with
periodic evaluation (e.g. the run that produced policies/sac-ic.onnx). Merges its result into
benchmarks/results.json under ``"train"`` (``"train_sbx"`` for a run with ``--backend sbx``;
``"train_sbx_pure_pursuit"`` for a residual run over pure pursuit).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import store

RESULTS = Path(__file__).resolve().parent / "results.json"


def sustained_bar(eval_csv: Path) -> dict:
    """The first periodic evaluation from which every later straight-path evaluation meets the bar.

    The first pass alone can be a policy that has learned nothing yet: from a zero start offset,
    walking straight ahead meets the bar. Holding it from then on is the learned behaviour.
    """
    import csv

    if not eval_csv.exists():
        return {"sustained_bar": None}
    with eval_csv.open() as f:
        rows = [r for r in csv.DictReader(f) if r["path"] == "straight"]
    start = None
    for r in rows:
        # A failed evaluation restarts the search: the bar must hold from `start` to the end.
        start = (start or r) if r["passes_bar"] == "True" else None
    return {
        "sustained_bar": (
            {
                "env_steps": int(start["timesteps"]),
                "wall_s": float(start["wall_s"]),
                "evaluations_after": sum(
                    int(r["timesteps"]) >= int(start["timesteps"]) for r in rows
                ),
            }
            if start
            else None
        ),
        "what_sustained": "first evaluation from which the straight-path bar holds at every "
        "later periodic evaluation of the run",
    }


def produced_policies(run_dir: Path) -> dict:
    """The run's final and best policies on the straight path, with the bar verdict."""
    from offboard.simulated_config import load_simulated_config
    from offboard.training.callbacks import passes_bar
    from offboard.training.train import _evaluator

    evaluate = _evaluator(load_simulated_config(), ("straight",))
    out = {}
    for name in ("policy.onnx", "best.onnx"):
        if (run_dir / name).exists():
            s = evaluate(run_dir / name)["straight"]
            out[name] = {
                "rms_cross_track_m": round(s["rms_cross_track_m"], 4),
                "mean_cross_track_m": round(s["mean_cross_track_m"], 4),
                "completed": s["completed"],
                "passes_bar": passes_bar(s),
            }
    return out


def host_speed() -> float:
    """Wall ms of bare mj_step for 0.1 s of the robot's scene (home keyframe), median of 5."""
    from benchmarks.bench_env import bare_mj_step

    runs = [bare_mj_step(1.0) for _ in range(5)]
    return round(float(np.median([r["wall_s"] for r in runs])) * 100.0, 3)


def main() -> int:
    """Train (or read a run), print and merge into results.json."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--eval-every", type=int, default=2500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/bench-sac-ic")
    ap.add_argument("--from-run", default=None, help="read DIR/state.json instead of training")
    ap.add_argument(
        "--load-note",
        default=None,
        help="how loaded the machine was during the run (e.g. `uptime` before and after)",
    )
    args = ap.parse_args()
    host: dict | None = None
    if args.from_run:
        run_dir = Path(args.from_run)
        command = f"python benchmarks/bench_train.py --from-run {args.from_run}"
    else:
        import subprocess

        # The command as a user types it (defaults: backend, env layout, evaluation scenarios),
        # timed as a whole process, with the load before and after.
        run_dir = Path(args.out)
        cmd = ["salamander", "train", "--algo", "sac-ic", "--steps", str(args.steps)]
        cmd += ["--seed", str(args.seed), "--out", args.out, "--no-progress"]
        if args.eval_every != 2500:
            cmd += ["--eval-every", str(args.eval_every)]
        root = str(Path(__file__).resolve().parent.parent)
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])),
        }
        load0 = os.getloadavg()[0]
        host_before = host_speed()
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", *cmd], check=True, env=env, stdout=subprocess.DEVNULL)
        process_wall = time.perf_counter() - t0
        host = {"before": host_before, "after": host_speed()}
        if args.load_note is None:
            args.load_note = (
                f"1-min load {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end; "
                f"whole process {process_wall:.1f} s wall"
            )
        command = (
            f"python benchmarks/bench_train.py --steps {args.steps} "
            f"--eval-every {args.eval_every} --seed {args.seed} ({' '.join(cmd)})"
        )
    state = json.loads((run_dir / "state.json").read_text())
    first = state.get("first_bar")
    out = {
        "command": command,
        "training_command": state.get("command"),
        "date": time.strftime("%Y-%m-%d"),
        "machine": {
            "cpu": platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "what": "wall time (training + periodic evaluation) and env steps until the exported "
        "SAC-IC policy first meets the straight-path bar; target <= 1800 s",
        "reached_bar": first is not None,
        "wall_s_to_bar": first["wall_s"] if first else None,
        "env_steps_to_bar": first["timesteps"] if first else None,
        "straight_at_bar": (
            {
                k: first[k]
                for k in (
                    "rms_cross_track_m",
                    "mean_cross_track_m",
                    "max_cross_track_m",
                    "duration_s",
                )
            }
            if first
            else None
        ),
        "total_steps": state.get("timesteps"),
        "total_wall_s": state.get("wall_s"),
        "env_steps_per_wall_s": (
            round(state["timesteps"] / state["wall_s"], 1) if state.get("wall_s") else None
        ),
    }
    out.update(sustained_bar(run_dir / "eval.csv"))
    out["produced_policies_on_straight"] = produced_policies(run_dir)
    out["target_total_wall_s"] = 240
    out["load"] = {"note": args.load_note, "load_avg_1min_now": round(os.getloadavg()[0], 2)}
    if host is not None:
        # The wall-time target is absolute, and this shared host's speed varies (up to ~3x over
        # a day): bare mj_step of the same scene before and after says how fast it ran.
        out["host_bare_mj_step_ms_per_0.1s_sim"] = host
    backend = state.get("backend", "sb3")
    out["backend"] = backend
    prior = state.get("prior", "none")
    out["prior"] = prior
    print(json.dumps(out, indent=2))
    # One key per SAC backend and prior, so the figures of each configuration stand side by side.
    key = "train" if backend == "sb3" else f"train_{backend}"
    store(key if prior == "none" else f"{key}_{prior.replace('-', '_')}", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
