"""Fair-comparison runs in lockstep simulation: speed-matched classical controllers, the sway floor.

The pure parts are in :mod:`offboard.fair_comparison`; this module only builds the callbacks that
run the simulated robot (`offboard.evaluation`) and hands them over.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from offboard.evaluation import EpisodeResult, evaluate
from offboard.fair_comparison import (
    MATCH_TOLERANCE,
    ComparisonPoint,
    CrossTrackFigures,
    StrideMatch,
    cycle_samples,
    gait_averaged,
    match_stride,
    phase_table,
    sway_about_line,
    walking_speed,
)
from offboard.simulated_config import SimulatedOffboardConfig
from simulation.lockstep import LockstepRobot
from wire.command import LocomotionCommand

#: Controllers whose stride budget is their config's ``base_stride``.
STRIDE_CONTROLLERS = ("pi", "pure-pursuit")
#: Seconds of an open-loop walk left out before measuring: the start-up ramp and first cycles.
SETTLE_S = 4.0


def with_base_stride(
    cfg: SimulatedOffboardConfig, controller: str, stride: float
) -> SimulatedOffboardConfig:
    """``cfg`` with the base stride of ``controller`` (pi or pure-pursuit) set to ``stride`` (m)."""
    if controller not in STRIDE_CONTROLLERS:
        raise ValueError(
            f"controller {controller!r} has no stride budget; use one of {STRIDE_CONTROLLERS}"
        )
    section = replace(cfg.controllers.section(controller), base_stride=stride)
    sections = {**cfg.controllers.sections, controller: section}
    return replace(cfg, controllers=replace(cfg.controllers, sections=sections))


def base_stride(cfg: SimulatedOffboardConfig, controller: str) -> float:
    """The configured base stride (m) of ``controller``."""
    return float(cfg.controllers.section(controller).base_stride)


def gait_timing(robot: str = "salamander") -> tuple[float, float]:
    """(gait period, tick period) in seconds of the lockstep robot."""
    with LockstepRobot(robot) as sim:
        return 1.0 / sim.controller.cfg.gait.frequency_hz, sim.period


def cycle_figures(result: EpisodeResult, robot: str = "salamander") -> CrossTrackFigures:
    """Raw and gait-cycle-averaged cross-track figures of an evaluated run."""
    period, tick = gait_timing(robot)
    e = result.path.cross_track_many(result.xy)
    return gait_averaged(e, cycle_samples(period, tick))


def run_speed(result: EpisodeResult, robot: str = "salamander") -> float:
    """Forward speed (m/s) of an evaluated run after its first SETTLE_S (the start transient),
    its gait's sway averaged out (:func:`~offboard.fair_comparison.walking_speed`): the speed an
    open-loop floor walk is matched to."""
    period, tick = gait_timing(robot)
    return walking_speed(result.xy[round(SETTLE_S / tick) :], tick, cycle_samples(period, tick))


@dataclass(frozen=True)
class SpeedMatchedRun:
    """A classical controller run at the stride that matches a completion time."""

    controller: str
    path: str
    match: StrideMatch
    result: EpisodeResult


def speed_matched(
    controller: str,
    path_spec: str,
    target_s: float,
    cfg: SimulatedOffboardConfig,
    start_offset_m: float = 0.0,
    tol: float = MATCH_TOLERANCE,
    max_evals: int = 6,
    robot: str = "salamander",
) -> SpeedMatchedRun:
    """Search ``controller``'s base stride so its completion time on ``path_spec`` matches
    ``target_s`` within ``tol``; an incomplete run counts as infinitely slow."""
    results: dict[float, EpisodeResult] = {}

    def completion(stride: float) -> float:
        res = evaluate(
            path_spec,
            controller,
            with_base_stride(cfg, controller, stride),
            start_offset_m=start_offset_m,
            robot=robot,
        )
        results[stride] = res
        return res.metrics.duration_s if res.metrics.completed else float("inf")

    with LockstepRobot(robot) as sim:
        limits = sim.controller.limits
    lo = max(limits.stride_max * 0.1, 1e-3)
    m = match_stride(
        completion,
        target_s,
        lo,
        limits.stride_max,
        base_stride(cfg, controller),
        tol,
        max_evals,
        exponent=-1.0,
    )
    return SpeedMatchedRun(controller, path_spec, m, results[m.stride])


@dataclass(frozen=True)
class SwayFloor:
    """The open-loop straight walk whose speed matches a target: its sway about its own line."""

    target_speed_mps: float
    match: StrideMatch  # stride -> speed along the line
    rms_m: float  # RMS distance of the trunk from the walk's best-fit line
    cycle_rms_m: float  # the same after the one-cycle moving average (the line's own wobble)


def _walk_after_settle(
    sim: LockstepRobot, seconds: float, command: Callable[[int], LocomotionCommand | None]
) -> tuple[np.ndarray, float]:
    """Tick ``sim`` from its reset for SETTLE_S + ``seconds``, ``command(i)`` giving tick i's new
    command (None: hold the last); trunk xy (N, 2) after SETTLE_S and the tick period (s)."""
    settle = round(SETTLE_S / sim.period)
    xy = []
    cmd = LocomotionCommand()
    for i in range(settle + round(seconds / sim.period)):
        new = command(i)
        if new is not None:
            cmd = new
        sim.tick(cmd)
        if i >= settle:
            p = sim.trunk_pose().position
            xy.append((float(p[0]), float(p[1])))
    return np.array(xy), sim.period


def open_loop_walk(
    stride: float, seconds: float, robot: str = "salamander"
) -> tuple[np.ndarray, float]:
    """Trunk xy (N, 2) of a straight walk with both strides ``stride`` and no spine offset, after
    SETTLE_S, and the tick period (s)."""
    with LockstepRobot(robot) as sim:
        sim.reset()
        cmd = LocomotionCommand(stride, stride, 0.0)
        return _walk_after_settle(sim, seconds, lambda _i: cmd)


def sway_floor(
    speed_mps: float,
    seconds: float = 30.0,
    tol: float = MATCH_TOLERANCE,
    max_evals: int = 6,
    robot: str = "salamander",
) -> SwayFloor:
    """Walk straight open loop at the stride whose speed matches ``speed_mps`` and measure the
    RMS distance of the trunk from the walk's best-fit line (the gait's own sway)."""
    walks: dict[float, tuple[np.ndarray, float]] = {}

    def speed(stride: float) -> float:
        walks[stride] = open_loop_walk(stride, seconds, robot)
        return sway_about_line(*walks[stride]).speed_mps

    with LockstepRobot(robot) as sim:
        limits = sim.controller.limits
        start = sim.controller.cfg.default_stride_m
        period = 1.0 / sim.controller.cfg.gait.frequency_hz
    m = match_stride(speed, speed_mps, 1e-3, limits.stride_max, start, tol, max_evals, exponent=1.0)
    xy, tick = walks[m.stride]
    line = sway_about_line(xy, tick)
    centre = xy.mean(axis=0)
    normal = np.array((-np.sin(line.heading_rad), np.cos(line.heading_rad)))
    lateral = (xy - centre) @ normal
    return SwayFloor(
        speed_mps, m, line.rms_m, gait_averaged(lateral, cycle_samples(period, tick)).cycle_rms_m
    )


@dataclass(frozen=True)
class GaitFloor:
    """A run's gait replayed open loop (its mean command per gait phase): speed and sway."""

    table: np.ndarray  # (bins, 3) command per gait-phase bin
    speed_mps: float
    rms_m: float  # RMS distance of the trunk from the walk's best-fit line
    heading_drift_rad: float  # heading of the best-fit line against the start heading


def phase_locked_walk(
    table: np.ndarray,
    seconds: float,
    control_period_s: float,
    robot: str = "salamander",
) -> tuple[np.ndarray, float]:
    """Trunk xy (N, 2) after SETTLE_S of an open-loop walk holding, each control period, the
    ``table`` row of the gait phase at the period's start; and the tick period (s)."""
    bins = len(table)
    with LockstepRobot(robot) as sim:
        sim.reset()
        f = sim.controller.cfg.gait.frequency_hz
        per_period = max(1, round(control_period_s / sim.period))

        def command(i: int) -> LocomotionCommand | None:
            if i % per_period:
                return None
            row = table[min(int((sim.t * f) % 1.0 * bins), bins - 1)]
            return LocomotionCommand(float(row[0]), float(row[1]), float(row[2]))

        return _walk_after_settle(sim, seconds, command)


def gait_floor(
    result: EpisodeResult,
    control_period_s: float,
    seconds: float = 40.0,
    bins: int = 10,
    robot: str = "salamander",
) -> GaitFloor:
    """The sway floor of the gait a run walked at its own speed: its commands averaged per gait
    phase (:func:`phase_table`, after SETTLE_S) and replayed open loop on the nominal robot."""
    with LockstepRobot(robot) as sim:
        f = sim.controller.cfg.gait.frequency_hz
    table = phase_table(result.commands, control_period_s, f, bins, SETTLE_S, result.start_s)
    xy, tick = phase_locked_walk(table, seconds, control_period_s, robot)
    line = sway_about_line(xy, tick)
    return GaitFloor(table, line.speed_mps, line.rms_m, line.heading_rad)


#: Controllers of a comparison by default: the learned ones first, then the classical ones.
CONTROLLERS = ("sac-ic", "sac", "pi", "pure-pursuit")


@dataclass(frozen=True)
class PathComparison:
    """Every controller on one path (as configured, and the classical ones speed-matched)."""

    path: str
    points: list[ComparisonPoint]
    figures: dict[str, CrossTrackFigures]  # label -> raw and cycle-averaged figures
    matches: dict[str, StrideMatch]  # label of a speed-matched run -> its search


def compare_on_path(
    path_spec: str,
    cfg: SimulatedOffboardConfig,
    controllers: tuple[str, ...] = CONTROLLERS,
    match_to: str | None = "sac-ic",
    start_offset_m: float = 0.0,
    robot: str = "salamander",
) -> PathComparison:
    """Run ``controllers`` on ``path_spec`` and, for each classical one, a run with its stride
    budget matched to ``match_to``'s completion time (label ``<name>@<match_to>-speed``)."""
    points, figures, matches = [], {}, {}

    def add(label: str, res: EpisodeResult) -> None:
        m = res.metrics
        f = cycle_figures(res, robot)
        points.append(
            ComparisonPoint(path_spec, label, m.duration_s, f.rms_m, f.max_m, m.completed)
        )
        figures[label] = f

    results = {}
    for name in controllers:
        results[name] = evaluate(path_spec, name, cfg, start_offset_m=start_offset_m, robot=robot)
        add(name, results[name])
    if match_to is not None and match_to in results:
        target = results[match_to].metrics.duration_s
        for name in controllers:
            if name in STRIDE_CONTROLLERS:
                run = speed_matched(name, path_spec, target, cfg, start_offset_m, robot=robot)
                label = f"{name}@{match_to}-speed"
                add(label, run.result)
                matches[label] = run.match
    return PathComparison(path_spec, points, figures, matches)
