"""The results report (docs/results.md and docs/figures/): every controller on every path.

SAC-IC, SAC, PI and pure pursuit on the straight path from 3 start offsets (paper Fig. 5), the
sine (Fig. 6), circle and figure-8, over several mocap-noise seeds; the fair comparison (error
against completion time, the classical controllers speed-matched to SAC-IC, the gait-cycle-averaged
error and the open-loop sway floor); every seed policy on the named and validation paths; and the
shipped controllers under perturbed dynamics and mocap. Every closed-loop run is
`offboard.evaluation.run_episode`, the loop `salamander eval` runs; the tables are
`offboard.results_tables`. `salamander results` is its command line.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from offboard.path_generator import ValidationScenario
from offboard.results_tables import CELL_LEGEND, parse_seed_file, seed_table
from simulation.perturbations import Perturbation

ROOT = Path(__file__).resolve().parents[1]
#: The shipped SAC-IC and its ablation SAC, SAC-IC in the paper's configuration (straight paths
#: only), and the classical controllers (pure pursuit also with integral action).
CONTROLLERS = ("sac-ic", "sac", "sac-ic-paper", "pi", "pure-pursuit", "pure-pursuit-integral")
STRAIGHT_OFFSETS = (0.2, 0.0, -0.2)
OTHER_PATHS = ("sine", "circle", "figure-8")
#: The named paths of the fair comparison and the seed table (nominal start).
NAMED_PATHS = ("straight", *OTHER_PATHS)
#: The perturbations of the robustness table; the first is the nominal robot (the driver's
#: command latency is 0 s and the default mocap perfect).
PERTURBATIONS = {
    "nominal (command latency 0 ms)": Perturbation(command_latency_s=0.0),
    "command latency 50 ms": Perturbation(command_latency_s=0.05),
    "command latency 100 ms": Perturbation(command_latency_s=0.1),
    "mocap noise 1 mm": Perturbation(mocap_noise_m=0.001),
    "mocap noise 3 mm": Perturbation(mocap_noise_m=0.003),
    "mocap noise 5 mm": Perturbation(mocap_noise_m=0.005),
    "10 % mocap dropouts": Perturbation(mocap_dropout=0.1),
    "friction x0.5": Perturbation(friction_scale=0.5),
    "friction x1.5": Perturbation(friction_scale=1.5),
    "trunk mass x0.8": Perturbation(trunk_mass_scale=0.8),
    "trunk mass x1.2": Perturbation(trunk_mass_scale=1.2),
    "servo kp x0.7": Perturbation(kp_scale=0.7),
    "servo kp x1.3": Perturbation(kp_scale=1.3),
    "spine residual -0.05 rad": Perturbation(spine_offset_rad=-0.05),
    "spine residual +0.05 rad": Perturbation(spine_offset_rad=0.05),
}
#: The paths and controllers of the robustness table (the shipped SAC-IC first).
ROBUST_PATHS = ("straight", "sine")
ROBUST_CONTROLLERS = ("sac-ic", "sac", "pi", "pure-pursuit", "pure-pursuit-integral")
#: The controller the fair comparison matches the others' speed to.
REFERENCE = "sac-ic"
#: Where the seed policies are looked for (``<algorithm>-s<seed>.onnx``).
SEED_DIR = ROOT / "policies" / "seeds"
#: The algorithms of the seed table, in its order.
SEED_ALGOS = ("sac-ic", "sac")
REL = Path("figures")  # the figures directory as the markdown links it


def _episode(name, path_spec, cfg, seed, offset=0.0, perturb=None, yaw=0.0):
    """One lockstep episode of controller ``name`` (or an .onnx file) on ``path_spec`` from
    ``offset`` m beside its start, turned ``yaw`` rad, robot and mocap changed by ``perturb``."""
    from offboard.controllers import controller_from_config
    from offboard.evaluation import run_episode, start_beside
    from offboard.paths import make_path
    from simulation.perturbations import perturbed_mocap, perturbed_robot

    perturb = perturb or Perturbation()
    cfg = replace(cfg, sim_mocap=perturbed_mocap(cfg.sim_mocap, perturb))
    path = make_path(path_spec, cfg.highlevel.path.spacing, cfg.highlevel.path)
    with perturbed_robot(perturb, "salamander") as sim:
        ctrl = controller_from_config(name, cfg, sim.controller.limits)
        return run_episode(sim, path, ctrl, cfg, seed, start_beside(path, offset, yaw))


@dataclass(frozen=True)
class Job:
    """A run of the report other than one episode (a stride search, an open-loop walk):
    ``fn(*args)`` in a worker process; ``fn`` is a module-level function."""

    fn: Callable[..., Any]
    args: tuple


def _episode_task(task: tuple | Job):
    if isinstance(task, Job):
        return task.fn(*task.args)
    return _episode(*task)


def run_episodes(
    tasks: dict[tuple, tuple], jobs: int, on_done: Callable[[int, int, tuple], None] | None = None
) -> dict:
    """Every episode of ``tasks`` (key -> episode arguments or a :class:`Job`) in ``jobs``
    processes; ``on_done(done, total, key)`` after each one (the CLI draws its progress line
    with it)."""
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
        "periodic evaluations of each shipped policy's run (policies/*_eval.csv, nominal robot). "
        "One evaluation can land near zero by chance; how much the offset wanders "
        "from one evaluation to the next is the steady-state behaviour.",
        "",
        "| policy | steps | mean, signed (cm) | mean of \\|mean\\| (cm) | largest \\|mean\\| (cm) |",
        "|---|---|---|---|---|",
    ]
    for name in ("sac-ic", "sac", "sac-ic-paper"):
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
    """What `salamander results` runs and where it writes (``quick``: one seed; no robustness,
    seed table or speed matching)."""

    seeds: int = 3
    mocap_noise: float = 0.001  # position noise std of the seeded runs, m
    out: Path = ROOT / "docs" / "results.md"
    figures: Path = ROOT / "docs" / "figures"
    config: str | None = None  # planner config YAML (None: the shipped one)
    jobs: int = 1
    quick: bool = False
    seed_policies: Path = SEED_DIR
    seeds_table: Path = ROOT / "docs" / "seeds.md"


def seed_policies(folder: str | Path) -> dict[str, dict[int, Path]]:
    """The seed policies of ``folder`` per algorithm (SEED_ALGOS order), seed -> file; an absent
    folder has none. Files not named ``<algorithm>-s<seed>.onnx`` are left out."""
    root = Path(folder)
    found: dict[str, dict[int, Path]] = {a: {} for a in SEED_ALGOS}
    if root.is_dir():
        for f in sorted(root.glob("*.onnx")):
            parsed = parse_seed_file(f.name)
            if parsed is not None:
                found[parsed[0]][parsed[1]] = f
    return {a: dict(sorted(s.items())) for a, s in found.items() if s}


def seed_scenarios() -> list[ValidationScenario]:
    """The paths every seed runs: the named paths from their start, then the validation set."""
    from offboard.path_generator import validation_scenarios

    named = [ValidationScenario(p, p, 0.0, 0.0) for p in NAMED_PATHS]
    return named + validation_scenarios()


def seed_tasks(
    policies: dict[str, dict[int, Path]], scenarios: list[ValidationScenario], cfg: Any
) -> dict[tuple, tuple]:
    """Every seed policy on every scenario: key ("seed", algorithm, seed, scenario name)."""
    return {
        ("seed", algo, sd, s.name): (
            str(f),
            s.path_file,
            cfg,
            0,
            s.start_offset_m,
            None,
            s.start_yaw_rad,
        )
        for algo, files in policies.items()
        for sd, f in files.items()
        for s in scenarios
    }


def _shipped_seed(algo: str, files: dict[int, Path], shipped_dir: Path) -> int | None:
    # The shipped policy is one of the seeds, byte for byte.
    shipped = shipped_dir / f"{algo}.onnx"
    if not shipped.is_file():
        return None
    blob = shipped.read_bytes()
    return next((sd for sd, f in files.items() if f.read_bytes() == blob), None)


def seed_section(
    res: dict,
    data: dict,
    policies: dict[str, dict[int, Path]],
    scenarios: list[ValidationScenario],
    folder: Path,
    shipped_dir: Path = ROOT / "policies",
) -> list[str]:
    """Markdown: per algorithm the seed x path table (the runs of :func:`seed_tasks`)."""
    lines = [
        "## Every seed on every path",
        "",
        "Each seed policy of the shipped configuration (`"
        + _shown(folder)
        + "/<algorithm>-s<seed>.onnx`) on the named paths from their start and on every path of "
        "the validation set (offboard/validation/) from its manifest's start; default config, "
        "seed 0, no mocap noise. (shipped): the seed whose file is the shipped policy.",
        "",
        CELL_LEGEND,
        "",
    ]
    if not policies:
        return [*lines, f"No seed policies found in `{_shown(folder)}`: no seed table.", ""]
    names = [s.name for s in scenarios]
    for algo, files in policies.items():
        runs = {(sd, n): res[("seed", algo, sd, n)].summary() for sd in files for n in names}
        for (sd, n), r in runs.items():
            data[f"seeds/{algo}/s{sd}/{n}"] = r
        shipped = _shipped_seed(algo, files, shipped_dir)
        lines += [f"### {algo}", "", *seed_table(algo, runs, list(files), names, shipped)]
    return lines


def seed_report(
    folder: str | Path,
    scenarios: list[ValidationScenario],
    cfg: Any,
    jobs: int = 1,
    shipped_dir: Path = ROOT / "policies",
) -> list[str]:
    """The seed section alone: run every seed policy of ``folder`` on ``scenarios``."""
    policies = seed_policies(folder)
    res = run_episodes(seed_tasks(policies, scenarios, cfg), max(1, jobs))
    return seed_section(res, {}, policies, scenarios, Path(folder), shipped_dir)


def _shown(p: Path) -> str:
    p = Path(p).resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def episode_tasks(
    base: Any,
    noisy: Any,
    seeds: int,
    quick: bool,
    policies: dict[str, dict[int, Path]] | None = None,
    scenarios: list[ValidationScenario] | None = None,
) -> dict[tuple, tuple]:
    """Every episode of the report: key -> the arguments of one episode (seed policies,
    robustness and the curves' nominal runs only when not ``quick``)."""
    tasks: dict[tuple, tuple] = {}
    for name in CONTROLLERS:
        # A quick report compares on the straight path only: the curves' runs are the long ones.
        for spec in ("straight",) if quick else NAMED_PATHS:
            tasks[("nominal", spec, name)] = (name, spec, base, 0, 0.0, None)
        for o in STRAIGHT_OFFSETS:
            for sd in range(seeds):
                tasks[("straight", name, o, sd)] = (name, "straight", noisy, sd, o, None)
        for spec in OTHER_PATHS:
            for sd in range(seeds):
                tasks[(spec, name, sd)] = (name, spec, noisy, sd, 0.0, None)
    if not quick:
        for label, p in PERTURBATIONS.items():
            for spec in ROBUST_PATHS:
                for name in ROBUST_CONTROLLERS:
                    tasks[("robust", label, spec, name)] = (name, spec, base, 0, 0.0, p)
        if policies:
            tasks.update(seed_tasks(policies, scenarios or [], base))
    return tasks


def fair_jobs(res: dict, base: Any) -> dict[tuple, Job]:
    """The runs that need the reference's nominal runs first: the classical controllers
    speed-matched to it on every named path, the equal-stride sway floor at its speed on each,
    and its own straight-path gait replayed open loop."""
    from offboard.fair_runs import (
        STRIDE_CONTROLLERS,
        gait_floor,
        run_speed,
        speed_matched,
        sway_floor,
    )

    jobs: dict[tuple, Job] = {}
    for spec in NAMED_PATHS:
        ref = res[("nominal", spec, REFERENCE)]
        if not ref.metrics.completed:
            continue
        for name in STRIDE_CONTROLLERS:
            target = ref.metrics.duration_s
            jobs[("match", spec, name)] = Job(speed_matched, (name, spec, target, base))
        jobs[("floor", spec)] = Job(sway_floor, (run_speed(ref),))
    straight = res[("nominal", "straight", REFERENCE)]
    if straight.metrics.completed:
        jobs[("gait-floor",)] = Job(gait_floor, (straight, base.loop.control_period_s))
    return jobs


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
        "tick; `mean` is signed (left of the path positive: the steady-state offset). "
        "policies/README.md says how the shipped policies were trained.",
        "",
    ]


def _eval_section(res: dict, data: dict) -> list[str]:
    # The `salamander eval` headline: default config, seed 0, no noise.
    lines = ["## `salamander eval --path straight` (default config, seed 0)", "", HEADER]
    for name in CONTROLLERS:
        a = _agg([res[("nominal", "straight", name)]])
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


def _floor_lines(res: dict, data: dict, spec: str, ref: dict) -> list[str]:
    """The sway floors of one path at the reference's speed; on the straight path also its own
    gait's floor and the straight-path bars (quick reports have no floors: undetermined)."""
    from offboard.fair_runs import run_speed
    from offboard.results_tables import Floor, floor_text, straight_bar

    lines: list[str] = []
    floors: list[Floor] = []
    floor = res.get(("floor", spec))
    if floor is not None:
        f = Floor(
            f"equal-stride walk, stride {floor.match.stride * 1000:.0f} mm",
            floor.match.value,
            floor.target_speed_mps,
            floor.rms_m,
        )
        data[f"fair/{spec}/sway_floor"] = {
            "stride_m": floor.match.stride,
            "speed_mps": f.speed_mps,
            "target_mps": f.target_mps,
            "rms_m": f.rms_m,
            "cycle_rms_m": floor.cycle_rms_m,
        }
        lines += [f"Open-loop sway floor at {REFERENCE}'s speed: {floor_text(f)}.", ""]
        floors.append(f)
    if spec != "straight":
        return lines
    gait = res.get(("gait-floor",))
    if gait is not None:
        g = Floor(
            f"{REFERENCE}'s own gait replayed open loop",
            gait.speed_mps,
            run_speed(res[("nominal", "straight", REFERENCE)]),
            gait.rms_m,
        )
        data["fair/straight/gait_floor"] = {
            "speed_mps": g.speed_mps,
            "target_mps": g.target_mps,
            "rms_m": g.rms_m,
            "heading_drift_rad": gait.heading_drift_rad,
        }
        lines += [f"Its own gait's floor: {floor_text(g)}.", ""]
        floors.append(g)
    return [
        *lines,
        f"**Straight-path bars for {REFERENCE}** (the first floor matched in speed):",
        "",
        *straight_bar(ref, floors),
        "",
    ]


def _fair_section(res: dict, data: dict, figs: Path) -> list[str]:
    from offboard.fair_comparison import (
        MATCH_TOLERANCE,
        ComparisonPoint,
        figure_name,
        plot_pareto,
    )
    from offboard.fair_runs import SETTLE_S
    from offboard.results_tables import fair_table

    lines = [
        "## Error against completion time (fair comparison)",
        "",
        "Default config, seed 0, no mocap noise, nominal start. Beside every controller as "
        f"configured, PI and pure pursuit run with the stride budget whose completion time "
        f"matches {REFERENCE}'s within {MATCH_TOLERANCE * 100:g} % "
        f"(`<controller>@{REFERENCE}-speed`, "
        "offboard/fair_runs.py; when no stride reaches it, the closest is shown). The "
        "cycle-averaged RMS is the RMS of the cross-track error's moving average over one gait "
        "cycle (the error without the gait's own sway); the sway floor is the RMS distance of "
        f"an open-loop straight walk from its best-fit line, at {REFERENCE}'s forward speed "
        f"after the first {SETTLE_S:g} s (docs/comparison.md).",
        "",
    ]
    points = []
    for spec in [p for p in NAMED_PATHS if ("nominal", p, REFERENCE) in res]:
        runs: dict[str, dict] = {n: res[("nominal", spec, n)].summary() for n in CONTROLLERS}
        matches = {}
        for name in CONTROLLERS:
            run = res.get(("match", spec, name))
            if run is not None:
                label = f"{name}@{REFERENCE}-speed"
                runs[label] = run.result.summary()
                matches[label] = run.match
        for label, r in runs.items():
            data[f"fair/{spec}/{label}"] = r
            points.append(
                ComparisonPoint(
                    spec,
                    label,
                    r["duration_s"],
                    r["rms_cross_track_m"],
                    r["max_cross_track_m"],
                    r["completed"],
                )
            )
        lines += [f"### {spec}", "", *fair_table(runs, matches, REFERENCE)]
        ref = runs[REFERENCE]
        if ref["completed"]:
            lines += _floor_lines(res, data, spec, ref)
        else:
            lines += [f"{REFERENCE} did not complete: no speed matching, no sway floor.", ""]
        lines += [f"![{spec}: error against completion time]({REL}/{figure_name(spec)})", ""]
    plot_pareto(points, figs)
    return lines


def _robustness_section(res: dict, data: dict) -> list[str]:
    from offboard.results_tables import CELL_LEGEND, robustness_table

    lines = [
        "## Robustness (perturbed robot and mocap)",
        "",
        "Default config, seed 0, nominal start; one change per row, the rest nominal (no "
        "mocap noise, no dropouts). The trunk mass scales the trunk body alone; the spine "
        "residual is a zero offset shared by the spine servos (simulation/perturbations.py). "
        "The training ranges are in docs/training.md.",
        "",
        CELL_LEGEND,
        "",
    ]
    for spec in ROBUST_PATHS:
        runs = {}
        for label in PERTURBATIONS:
            for name in ROBUST_CONTROLLERS:
                r = res[("robust", label, spec, name)].summary()
                runs[(label, name)] = r
                data[f"robust/{label}/{spec}/{name}"] = r
        lines += [
            f"### {spec}",
            "",
            *robustness_table(list(PERTURBATIONS), ROBUST_CONTROLLERS, runs),
        ]
    return lines


def write_report(
    opts: ReportOptions, on_done: Callable[[int, int, tuple], None] | None = None
) -> float:
    """Run every episode, write the markdown, the plots, ``results.json`` and (unless quick) the
    seed table; the wall time, s.

    ``on_done(done, total, key)`` is called after each run; the speed-matched runs and sway
    floors, which need the reference's runs, come after the rest.
    """
    from offboard.fair_runs import STRIDE_CONTROLLERS
    from offboard.simulated_config import load_simulated_config

    t0 = time.perf_counter()
    base = load_simulated_config(opts.config)
    seeds = 1 if opts.quick else max(1, opts.seeds)
    noisy = replace(base, sim_mocap=replace(base.sim_mocap, noise_m=opts.mocap_noise))
    figs = Path(opts.figures)
    figs.mkdir(parents=True, exist_ok=True)
    policies = {} if opts.quick else seed_policies(opts.seed_policies)
    scenarios = seed_scenarios() if policies else []
    tasks = episode_tasks(base, noisy, seeds, opts.quick, policies, scenarios)
    # fair_jobs: per named path the stride searches and a floor, and one gait floor
    later = 0 if opts.quick else len(NAMED_PATHS) * (len(STRIDE_CONTROLLERS) + 1) + 1
    total = len(tasks) + later

    def first(n: int, _total: int, key: tuple) -> None:
        if on_done is not None:
            on_done(n, total, key)

    res = run_episodes(tasks, max(1, opts.jobs), first)
    if not opts.quick:
        done = len(res)

        def second(n: int, _total: int, key: tuple) -> None:
            if on_done is not None:
                on_done(done + n, done + _total, key)

        res.update(run_episodes(fair_jobs(res, base), max(1, opts.jobs), second))
    data: dict = {}
    lines = _intro(seeds, opts.mocap_noise)
    lines += _eval_section(res, data)
    lines += _fair_section(res, data, figs)
    lines += _straight_section(res, data, seeds, figs)
    lines += _path_sections(res, data, seeds, figs)
    if not opts.quick:
        lines += _robustness_section(res, data)
        seed_lines = seed_section(res, data, policies, scenarios, Path(opts.seed_policies))
        lines += seed_lines
        Path(opts.seeds_table).write_text("\n".join(["# Seed policies", "", *seed_lines[2:]]))
    lines += training_offsets()
    lines += [
        "## Learning curves",
        "",
        "![SAC-IC](../policies/sac-ic_learning_curve.png)",
        "![SAC](../policies/sac_learning_curve.png)",
        "![SAC-IC, the paper's configuration](../policies/sac-ic-paper_learning_curve.png)",
        "",
        f"_Wall time of this report: {time.perf_counter() - t0:.0f} s._",
        "",
    ]
    Path(opts.out).write_text("\n".join(lines))
    (figs / "results.json").write_text(json.dumps(data, indent=2))
    return time.perf_counter() - t0
