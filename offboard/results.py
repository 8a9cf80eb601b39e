"""The results report (docs/results.md and docs/figures/): every controller on every path.

SAC-IC, SAC, PI and pure pursuit on the straight path from 3 start offsets (paper Fig. 5), the
sine (Fig. 6), circle and figure-8, over several mocap-noise seeds; then the shipped policies under
dynamics perturbed beyond their training ranges. Every run is `offboard.evaluation.run_episode`,
the loop `salamander eval` runs. `salamander results` is its command line.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("sac-ic", "sac", "pi", "pure-pursuit")
STRAIGHT_OFFSETS = (0.2, 0.0, -0.2)
OTHER_PATHS = ("sine", "circle", "figure-8")
#: Perturbations outside the training ranges (friction 0.7-1.3, mass 0.9-1.1, servo gain 0.8-1.2,
#: command latency 0-0.02 s, mocap latency 0-0.02 s / noise 0-2 mm).
PERTURBATIONS = {
    "nominal": {},
    "friction x0.5": {"friction": 0.5},
    "friction x1.6": {"friction": 1.6},
    "mass x1.25": {"mass": 1.25},
    "servo gain x0.6": {"kp": 0.6},
    "command latency 50 ms": {"latency": 0.05},
    "mocap latency 50 ms, noise 3 mm": {"mocap_latency": 0.05, "mocap_noise": 0.003},
}
#: the controllers the robustness section runs (the shipped policies and PI)
ROBUST_CONTROLLERS = ("sac-ic", "sac", "pi")
REL = Path("figures")  # the figures directory as the markdown links it


def _episode(name, path_spec, cfg, seed, offset=0.0, perturb=None):
    """One lockstep episode of controller ``name`` on ``path_spec`` (dynamics ``perturb``)."""
    from offboard.controllers import controller_from_config
    from offboard.evaluation import run_episode, start_beside
    from offboard.paths import make_path
    from simulation.lockstep import LockstepRobot

    perturb = perturb or {}
    if "mocap_latency" in perturb or "mocap_noise" in perturb:
        cfg = replace(
            cfg,
            sim_mocap=replace(
                cfg.sim_mocap,
                latency_s=perturb.get("mocap_latency", 0.0),
                noise_m=perturb.get("mocap_noise", 0.0),
            ),
        )
    path = make_path(path_spec, cfg.highlevel.path.spacing, cfg.highlevel.path)
    with LockstepRobot("salamander") as sim:
        if any(k in perturb for k in ("friction", "mass", "kp", "latency")):
            sim.driver.randomize(
                perturb.get("friction", 1.0),
                perturb.get("mass", 1.0),
                perturb.get("kp", 1.0),
                perturb.get("latency"),
            )
        ctrl = controller_from_config(name, cfg, sim.controller.limits)
        return run_episode(sim, path, ctrl, cfg, seed, start_beside(path, offset))


def _episode_task(task: tuple):
    return _episode(*task)


def run_episodes(
    tasks: dict[tuple, tuple], jobs: int, on_done: Callable[[int, int, tuple], None] | None = None
) -> dict:
    """Every episode of ``tasks`` (key -> episode arguments) in ``jobs`` processes;
    ``on_done(done, total, key)`` after each one (the CLI draws its progress line with it)."""
    keys = list(tasks)
    out: dict = {}

    def note(k: tuple) -> None:
        if on_done is not None:
            on_done(len(out), len(keys), k)

    if jobs == 1:
        for k in keys:
            out[k] = _episode_task(tasks[k])
            note(k)
        return out
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(jobs) as pool:
        done = pool.map(_episode_task, [tasks[k] for k in keys], chunksize=2)
        for k, r in zip(keys, done, strict=True):
            out[k] = r
            note(k)
    return out


def _agg(results) -> dict:
    import numpy as np

    m = [r.metrics for r in results]
    return {
        "n": len(m),
        "completed": sum(x.completed for x in m),
        "rms": float(np.mean([x.rms_cross_track_m for x in m])),
        "rms_sd": float(np.std([x.rms_cross_track_m for x in m])),
        "max": float(np.max([x.max_cross_track_m for x in m])),
        "mean": float(np.mean([x.mean_cross_track_m for x in m])),
        "time": float(np.mean([x.duration_s for x in m])),
        "reasons": sorted({x.reason for x in m}),
    }


def _row(label: str, a: dict) -> str:
    return (
        f"| {label} | {a['completed']}/{a['n']} | {a['rms'] * 100:.2f} ± {a['rms_sd'] * 100:.2f}"
        f" | {a['max'] * 100:.1f} | {a['mean'] * 100:+.2f} | {a['time']:.1f} |"
    )


HEADER = (
    "| controller | completed | rms cross-track (cm) | max (cm) | mean, signed (cm) | "
    "time (s) |\n|---|---|---|---|---|---|"
)


def training_offsets(policies: Path = ROOT / "policies", last: int = 5) -> list[str]:
    """Markdown: the straight-path mean offset at the last periodic evaluations of each run."""
    import csv

    lines = [
        "## Steady-state offset during training",
        "",
        f"The signed mean cross-track error on `salamander eval --path straight` at the last {last} "
        "periodic evaluations of each shipped policy's run (policies/*_eval.csv, every 2500 steps, "
        "nominal robot). One evaluation can land near zero by chance; how much the offset wanders "
        "from one evaluation to the next is the steady-state behaviour.",
        "",
        "| policy | steps | mean, signed (cm) | mean of \\|mean\\| (cm) | largest \\|mean\\| (cm) |",
        "|---|---|---|---|---|",
    ]
    for name in ("sac-ic", "sac"):
        f = Path(policies) / f"{name}_eval.csv"
        if not f.exists():
            continue
        with f.open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["path"] == "straight"][-last:]
        if not rows:
            continue
        means = [float(r["mean_cross_track_m"]) * 100 for r in rows]
        lines.append(
            f"| {name} | {rows[0]['timesteps']}-{rows[-1]['timesteps']} | "
            + " ".join(f"{m:+.2f}" for m in means)
            + f" | {sum(abs(m) for m in means) / len(means):.2f} | {max(abs(m) for m in means):.2f} |"
        )
    lines.append("")
    return lines


@dataclass(frozen=True)
class ReportOptions:
    """What `salamander results` runs and where it writes (``quick``: one seed, no robustness)."""

    seeds: int = 3
    mocap_noise: float = 0.001  # position noise std of the seeded runs, m
    out: Path = ROOT / "docs" / "results.md"
    figures: Path = ROOT / "docs" / "figures"
    config: str | None = None  # planner config YAML (None: the shipped one)
    jobs: int = 1
    quick: bool = False


def episode_tasks(base: Any, noisy: Any, seeds: int, quick: bool) -> dict[tuple, tuple]:
    """Every episode of the report: key -> the arguments of one episode."""
    tasks: dict[tuple, tuple] = {}
    for name in CONTROLLERS:
        tasks[("eval", name)] = (name, "straight", base, 0, 0.0, None)
        for o in STRAIGHT_OFFSETS:
            for sd in range(seeds):
                tasks[("straight", name, o, sd)] = (name, "straight", noisy, sd, o, None)
        for spec in OTHER_PATHS:
            for sd in range(seeds):
                tasks[(spec, name, sd)] = (name, spec, noisy, sd, 0.0, None)
    if not quick:
        for label, p in PERTURBATIONS.items():
            for spec in ("straight", "sine"):
                for name in ROBUST_CONTROLLERS:
                    tasks[("robust", label, spec, name)] = (name, spec, base, 0, 0.0, p)
    return tasks


def _intro(seeds: int, mocap_noise: float) -> list[str]:
    return [
        "# Results",
        "",
        "Generated by `salamander results` "
        f"({time.strftime('%Y-%m-%d')}; {seeds} seed(s), mocap noise "
        f"{mocap_noise * 1000:g} mm per axis; default planner config otherwise). "
        "Every run is the lockstep closed loop of `salamander eval`: mocap mock -> the "
        "offboard service's high-level step (pose fusion -> path tracker -> supervisor -> "
        "controller) every 0.1 s -> onboard locomotion controller at 200 Hz on the MuJoCo "
        "driver. Cross-track error is measured on the true trunk position at every "
        "tick; `mean` is signed (left of the path positive: the steady-state offset). The "
        "policies were trained on straight paths only (policies/README.md).",
        "",
    ]


def _eval_section(res: dict, data: dict) -> list[str]:
    # The `salamander eval` headline: default config, seed 0, no noise.
    lines = ["## `salamander eval --path straight` (default config, seed 0)", "", HEADER]
    for name in CONTROLLERS:
        a = _agg([res[("eval", name)]])
        data[f"eval/straight/{name}"] = a
        lines.append(_row(name, a))
    return [*lines, ""]


def _straight_section(res: dict, data: dict, seeds: int, figs: Path) -> list[str]:
    from offboard.evaluation import plot_runs

    lines = [
        "## Straight path from 3 start offsets (paper Fig. 5)",
        "",
        f"Start offsets {', '.join(f'{o:+.1f}' for o in STRAIGHT_OFFSETS)} m (left +), "
        f"heading along the path; {seeds} seed(s) each.",
        "",
        HEADER,
    ]
    for name in CONTROLLERS:
        runs = {
            o: [res[("straight", name, o, sd)] for sd in range(seeds)] for o in STRAIGHT_OFFSETS
        }
        a = _agg([r for rs in runs.values() for r in rs])
        data[f"straight/{name}"] = a
        lines.append(_row(name, a))
        plot_runs(
            [(f"{name}, offset {o:+.1f} m", rs[0]) for o, rs in runs.items()],
            str(figs / f"straight_{name}.png"),
            f"{name}: straight path, 3 start offsets",
        )
    return [*lines, "", *[f"![straight {n}]({REL}/straight_{n}.png)" for n in CONTROLLERS], ""]


def _path_sections(res: dict, data: dict, seeds: int, figs: Path) -> list[str]:
    from offboard.evaluation import plot_runs

    titles = {"sine": "Sine path (paper Fig. 6)", "circle": "Circle", "figure-8": "Figure-8"}
    lines: list[str] = []
    for spec in OTHER_PATHS:
        lines += [f"## {titles[spec]}", "", HEADER]
        plots = []
        for name in CONTROLLERS:
            rs = [res[(spec, name, sd)] for sd in range(seeds)]
            a = _agg(rs)
            data[f"{spec}/{name}"] = a
            lines.append(_row(name, a))
            plots.append((name, rs[0]))
        plot_runs(plots, str(figs / f"{spec}.png"), f"{titles[spec]}: all controllers")
        lines += ["", f"![{spec}]({REL}/{spec}.png)", ""]
    return lines


def _robustness_section(res: dict, data: dict) -> list[str]:
    lines = [
        "## Robustness of the shipped policies (perturbed dynamics)",
        "",
        "Nominal start, seed 0, no mocap noise unless stated; every perturbation is "
        "outside the training randomization (docs/training.md).",
        "",
        "| perturbation | path | controller | completed | rms (cm) | max (cm) | "
        "mean (cm) | time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label in PERTURBATIONS:
        for spec in ("straight", "sine"):
            for name in ROBUST_CONTROLLERS:
                m = res[("robust", label, spec, name)].metrics
                data[f"robust/{label}/{spec}/{name}"] = m.as_dict()
                done = "yes" if m.completed else m.reason
                lines.append(
                    f"| {label} | {spec} | {name} | {done}"
                    f" | {m.rms_cross_track_m * 100:.2f}"
                    f" | {m.max_cross_track_m * 100:.1f}"
                    f" | {m.mean_cross_track_m * 100:+.2f} | {m.duration_s:.1f} |"
                )
    return [*lines, ""]


def write_report(
    opts: ReportOptions, on_done: Callable[[int, int, tuple], None] | None = None
) -> float:
    """Run every episode, write the markdown, the plots and ``results.json``; the wall time, s.

    ``on_done(done, total, key)`` is called after each episode.
    """
    from offboard.simulated_config import load_simulated_config

    t0 = time.perf_counter()
    base = load_simulated_config(opts.config)
    seeds = 1 if opts.quick else max(1, opts.seeds)
    noisy = replace(base, sim_mocap=replace(base.sim_mocap, noise_m=opts.mocap_noise))
    figs = Path(opts.figures)
    figs.mkdir(parents=True, exist_ok=True)
    res = run_episodes(episode_tasks(base, noisy, seeds, opts.quick), max(1, opts.jobs), on_done)
    data: dict = {}
    lines = _intro(seeds, opts.mocap_noise)
    lines += _eval_section(res, data)
    lines += _straight_section(res, data, seeds, figs)
    lines += _path_sections(res, data, seeds, figs)
    if not opts.quick:
        lines += _robustness_section(res, data)
    lines += training_offsets()
    lines += [
        "## Learning curves",
        "",
        "![SAC-IC](../policies/sac-ic_learning_curve.png)",
        "![SAC](../policies/sac_learning_curve.png)",
        "",
        f"_Wall time of this report: {time.perf_counter() - t0:.0f} s._",
        "",
    ]
    Path(opts.out).write_text("\n".join(lines))
    (figs / "results.json").write_text(json.dumps(data, indent=2))
    return time.perf_counter() - t0
