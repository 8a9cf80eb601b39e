"""Closed-loop path following in one process, in lockstep (`salamander eval`, training, results).

The paper's Fig. 2 loop without processes or zenoh: the simulated trunk pose goes through the
mocap mock (noise, latency, dropouts), then through the offboard service's high-level step
(pose fusion, path tracker, supervisor, controller) every high-level period, and the onboard
controller walks the MuJoCo robot for that period. Cross-track error is measured on the true
trunk position at every tick.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hal.types import Pose2D
from offboard.closed_loop import HighLevelLoop
from offboard.controllers import controller_from_config
from offboard.controllers.base import Controller
from offboard.fair_comparison import cycle_samples, gait_averaged
from offboard.metrics import TrackingMetrics, tracking_metrics
from offboard.paths import Path2D, make_path
from offboard.simulated_config import SimulatedOffboardConfig
from offboard.step import HighLevelStep
from simulation.lockstep import LockstepRobot
from simulation.mocap_stream import MocapMock
from wire.command import STOP

#: How a run that ended on a supervisor latch is reported (the rest report the verdict's reason).
COMPLETE = "complete"


@dataclass
class EpisodeResult:
    """Metrics and the recorded run (true trunk xy at every tick, commands per high-level step);
    ``start_s``: controller time of the first step (the stand before it, see run_episode)."""

    metrics: TrackingMetrics
    path: Path2D
    xy: np.ndarray
    commands: np.ndarray
    wall_s: float
    extra: dict = field(default_factory=dict)
    start_s: float = 0.0

    def summary(self) -> dict:
        """The JSON object `salamander eval --json` prints."""
        out = self.metrics.as_dict()
        out["wall_s"] = self.wall_s
        out["stand_s"] = round(self.start_s, 6)  # simulated time stood before the first step
        out.update(self.extra)
        return out


def run_episode(
    sim: LockstepRobot,
    path: Path2D,
    controller: Controller,
    cfg: SimulatedOffboardConfig,
    seed: int = 0,
    start: Pose2D | None = None,
    seconds_max: float | None = None,
    integral: bool | None = None,
) -> EpisodeResult:
    """Follow ``path`` with ``controller`` from ``start`` until completion, a stop, or timeout.

    The robot first stands ``cfg.sim_start.stand_s`` with its mocap streaming, as the robot does
    before it is armed; then the step runs once per control period, with the fusion, supervisor
    and recovery of the config's ``offboard:`` section. ``seconds_max`` and the duration count
    from the first step.
    """
    rng = np.random.default_rng(seed)
    highlevel = HighLevelStep.from_config(path, controller, cfg, 1, integral)
    loop = HighLevelLoop(sim, highlevel, MocapMock(cfg.sim_mocap, rng))
    loop.reset(path.start_pose if start is None else start)
    for _ in range(round(cfg.sim_start.stand_s / loop.period)):
        loop.advance(STOP)
    t0 = sim.t  # the run's clock starts at the first step, after the stand
    limit = cfg.loop.seconds_max if seconds_max is None else seconds_max
    xy: list[tuple[float, float]] = []
    cmds: list[tuple[float, float, float]] = []
    reason, completed = "timeout", False
    wall0 = time.perf_counter()
    while sim.t - t0 < limit:
        res = loop.step()
        if res.verdict.latched:
            completed = res.verdict.cause == COMPLETE
            reason = "completed" if completed else res.verdict.reason
            break
        cmd = res.command
        cmds.append((cmd.left, cmd.right, cmd.spine))
        failure = loop.advance(cmd, xy)
        if failure is not None:
            reason = failure
            break
    wall = time.perf_counter() - wall0
    arr = np.array(xy) if xy else np.zeros((0, 2))
    metrics = tracking_metrics(path, arr, sim.t - t0, completed, reason)
    extra = {"clamped": sim.driver.counters.total, "sim_per_wall": (sim.t - t0) / wall}
    extra.update(highlevel.figures())
    if len(arr):  # the error without the gait's own sway: its mean over each gait cycle
        window = cycle_samples(1.0 / sim.controller.cfg.gait.frequency_hz, sim.period)
        extra["cycle_rms_cross_track_m"] = gait_averaged(
            path.cross_track_many(arr), window
        ).cycle_rms_m
    return EpisodeResult(metrics, path, arr, np.array(cmds), wall, extra, t0)


def start_beside(path: Path2D, offset_m: float = 0.0, yaw_rad: float = 0.0) -> Pose2D:
    """A start ``offset_m`` to the left of the path's start heading (paper Fig. 5), turned ``yaw_rad``."""
    sp = path.start_pose
    return Pose2D(
        sp.x - math.sin(sp.yaw) * offset_m, sp.y + math.cos(sp.yaw) * offset_m, sp.yaw + yaw_rad
    )


def evaluate(
    path_spec: str,
    controller_name: str,
    cfg: SimulatedOffboardConfig,
    seed: int = 0,
    seconds_max: float | None = None,
    start_offset_m: float = 0.0,
    start_yaw_rad: float = 0.0,
    robot: str = "salamander",
    driver_kwargs: dict | None = None,
    integral_scale: float | None = None,
) -> EpisodeResult:
    """Build the path, controller and simulation, and run one episode (``integral_scale``: the
    policy's integral input multiplied by it, :mod:`offboard.controllers.integral_ablation`)."""
    path = make_path(path_spec, cfg.highlevel.path.spacing, cfg.highlevel.path)
    sim = LockstepRobot(robot, **(driver_kwargs or {}))
    try:
        controller = controller_from_config(controller_name, cfg, sim.controller.limits)
        if integral_scale is not None:
            from offboard.controllers.integral_ablation import IntegralScaled

            controller = IntegralScaled(controller, integral_scale)
        start = start_beside(path, start_offset_m, start_yaw_rad)
        return run_episode(sim, path, controller, cfg, seed, start, seconds_max)
    finally:
        sim.close()


def plot_xy(lines: list[tuple[np.ndarray, str, dict]], out: str, title: str = "") -> None:
    """Trunk paths in the world frame, x-y in metres, in the style of the paper's Fig. 5-9:
    each line is (points (N, 2), label, matplotlib keyword arguments)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for xy, label, style in lines:
        ax.plot(xy[:, 0], xy[:, 1], label=label, **style)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_runs(runs: list[tuple[str, EpisodeResult]], out: str, title: str = "") -> None:
    """Target path and trajectories in the style of the paper's Fig. 5-9."""
    path = runs[0][1].path
    target = {"color": "g", "linestyle": "--", "lw": 2}
    lines: list[tuple[np.ndarray, str, dict]] = [(path.points, "target path", target)]
    for _label, res in runs[1:]:
        if res.path is not path:  # runs on paths of their own (robots side by side)
            lines.append((res.path.points, "_nolegend_", target))
    for label, res in runs:
        rms = res.metrics.rms_cross_track_m * 100
        lines.append((res.xy, f"{label} (rms {rms:.1f} cm)", {"lw": 1.4}))
    plot_xy(lines, out, title)
