"""Replay a run's logged commands on the simulated robot and compare the two trunk paths.

A first sim-to-real check: the commands a log holds are fed, at their logged times, through the
onboard's mode machine (watchdog, STOP handling) to the onboard locomotion controller driving the
MuJoCo robot in lockstep; the simulated trunk path is compared with the logged mocap trajectory.

Time base: the onboard's simulation/loop clock. An offboard log maps its wall-clock records to it
with the onboard States it received (``stamp_ns`` is the onboard's wall clock when it sent the
State, ``sim_time_s`` the simulated time then; ``onboard_clock.offset_s`` moves the offboard's
own stamps onto the onboard's wall clock). An onboard log has loop time (``t``) in its States.
A log without simulated time (a real robot) is aligned at its first mocap sample.

Figures (:class:`ReplayMetrics`): RMS of the distance between the logged and the simulated trunk
at each logged mocap sample, drift per metre (final distance over the logged distance walked),
and the difference of the mean yaw rates (simulated minus logged).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.rotations import yaw_from_quat


class ReplayError(ValueError):
    """The log cannot be replayed (no commands, no mocap, no time base); names the log."""


@dataclass(frozen=True)
class LoggedCommand:
    """A command at onboard time ``t`` (s)."""

    t: float
    left_m: float
    right_m: float
    spine_rad: float
    stop: bool


@dataclass
class LoggedRun:
    """What a log says happened: commands and mocap trunk samples (t, x, y, yaw) on one clock."""

    path: Path
    commands: list[LoggedCommand]
    mocap: np.ndarray  # (N, 4)
    time_base: str  # "sim" (simulated/loop time) or "first-mocap" (aligned at the first sample)


def _median(values: list[float]) -> float:
    return float(np.median(np.asarray(values))) if values else math.nan


def load_run(path: str | Path) -> LoggedRun:
    """Commands and mocap samples of an offboard or onboard log, on the onboard's clock."""
    from wire.log_reader import read_log

    p = Path(path)
    cmds: list[tuple[int, dict[str, Any]]] = []
    mocap_wall: list[tuple[float, float, float, float]] = []
    mocap_sim: list[tuple[float, float, float, float]] = []
    offsets: list[float] = []  # onboard wall (s) minus onboard sim/loop time (s)
    loop_offsets: list[float] = []  # record time (s) minus loop time, onboard logs
    clock_offsets: list[float] = []  # onboard wall minus this host's wall (s)
    for channel, t_ns, rec in read_log(p):
        if channel == "/cmd":
            cmds.append((t_ns, rec))
        elif channel == "/mocap":
            yaw = yaw_from_quat(np.asarray(rec["quaternion"], float))
            mocap_wall.append((float(rec["t_capture"]), rec["x"], rec["y"], yaw))
        elif channel == "/pose" and "t_sim" in rec:
            if rec.get("tracked", True):
                pos = rec["position"]
                yaw = yaw_from_quat(np.asarray(rec["quaternion"], float))
                mocap_sim.append((float(rec["t_sim"]), pos[0], pos[1], yaw))
        elif channel == "/state":
            if rec.get("sim_time_s") is not None and rec.get("stamp_ns") is not None:
                offsets.append(rec["stamp_ns"] / 1e9 - rec["sim_time_s"])
            if rec.get("t") is not None:
                loop_offsets.append(t_ns / 1e9 - rec["t"])
            clock = rec.get("onboard_clock") or {}
            if clock.get("offset_s") is not None:
                clock_offsets.append(clock["offset_s"])
    if not cmds:
        raise ReplayError(f"{p}: no /cmd records to replay; record the run with --log")
    if not mocap_wall and not mocap_sim:
        raise ReplayError(f"{p}: no mocap trajectory (/mocap or /pose) to compare with")
    to_onboard = _median(clock_offsets) if clock_offsets else 0.0
    if mocap_sim:  # an onboard log: loop time is in its records
        base = _median(loop_offsets)
        if math.isnan(base):
            raise ReplayError(f"{p}: no /state records with loop time t")
        commands = [_command((t_ns / 1e9) - base, r) for t_ns, r in cmds]
        mocap = np.array(sorted(mocap_sim))
        return LoggedRun(p, commands, mocap, "sim")
    if offsets:
        base = _median(offsets)
        commands = [_command((t_ns / 1e9 + to_onboard) - base, r) for t_ns, r in cmds]
        mocap = np.array(sorted((t - base, x, y, yaw) for t, x, y, yaw in mocap_wall))
        return LoggedRun(p, commands, mocap, "sim")
    # A real robot: no simulated clock; start the replay at the first mocap sample.
    t0 = min(t for t, *_ in mocap_wall)
    commands = [_command((t_ns / 1e9 + to_onboard) - t0, r) for t_ns, r in cmds]
    mocap = np.array(sorted((t - t0, x, y, yaw) for t, x, y, yaw in mocap_wall))
    return LoggedRun(p, commands, mocap, "first-mocap")


def _command(t: float, rec: dict[str, Any]) -> LoggedCommand:
    return LoggedCommand(t, rec["left_m"], rec["right_m"], rec["spine_rad"], bool(rec["stop"]))


@dataclass(frozen=True)
class ReplayMetrics:
    """The comparison `salamander replay` prints."""

    rms_difference_m: float
    max_difference_m: float
    final_difference_m: float
    logged_distance_m: float
    drift_per_m: float | None  # final difference per metre walked (None: it did not walk)
    logged_yaw_rate_rad_s: float
    sim_yaw_rate_rad_s: float
    yaw_rate_difference_rad_s: float
    duration_s: float
    samples: int
    commands: int
    time_base: str

    def as_dict(self) -> dict[str, Any]:
        """Plain dict for JSON output."""
        return asdict(self)


def compare(
    logged: np.ndarray, sim: np.ndarray, commands: int = 0, time_base: str = "sim"
) -> ReplayMetrics:
    """Metrics of two trunk paths sampled at the same times: rows (t, x, y, yaw) (pure)."""
    d = np.hypot(logged[:, 1] - sim[:, 1], logged[:, 2] - sim[:, 2])
    walked = _walked(logged)
    duration = float(logged[-1, 0] - logged[0, 0]) if len(logged) > 1 else 0.0

    def yaw_rate(rows: np.ndarray) -> float:
        if duration <= 0.0:
            return 0.0
        yaw = np.unwrap(rows[:, 3])
        return float((yaw[-1] - yaw[0]) / duration)

    lr, sr = yaw_rate(logged), yaw_rate(sim)
    return ReplayMetrics(
        rms_difference_m=float(np.sqrt(np.mean(d**2))),
        max_difference_m=float(d.max()),
        final_difference_m=float(d[-1]),
        logged_distance_m=walked,
        drift_per_m=float(d[-1] / walked) if walked > 0.05 else None,
        logged_yaw_rate_rad_s=lr,
        sim_yaw_rate_rad_s=sr,
        yaw_rate_difference_rad_s=sr - lr,
        duration_s=duration,
        samples=len(logged),
        commands=commands,
        time_base=time_base,
    )


WALKED_EVERY_S = 0.5  # sampling of the distance walked: mocap noise must not add length


def _walked(rows: np.ndarray) -> float:
    """Length of the path through the samples taken every WALKED_EVERY_S (and the last)."""
    if len(rows) < 2:
        return 0.0
    picks = np.searchsorted(rows[:, 0], np.arange(rows[0, 0], rows[-1, 0], WALKED_EVERY_S))
    idx = np.unique(np.append(picks, len(rows) - 1))
    return float(np.hypot(np.diff(rows[idx, 1]), np.diff(rows[idx, 2])).sum())


@dataclass
class ReplayResult:
    """Metrics, and both trajectories (t, x, y, yaw) at the logged sample times."""

    metrics: ReplayMetrics
    logged: np.ndarray
    simulated: np.ndarray


def replay(
    run: LoggedRun,
    robot: str = "salamander",
    rate_hz: float = 200.0,
    modes: Any | None = None,
    step_hook: Any | None = None,
    stand_ramp_s: float = 0.0,
) -> ReplayResult:
    """Feed ``run``'s commands to the onboard controller on the simulated robot, in lockstep.

    The robot starts standing at the first logged mocap pose; before that sample it stands
    (the logged robot stood there too). ``modes``: the onboard's ModeConfig (watchdog timeout);
    ``stand_ramp_s``: the onboard's soft start, during which it takes no gait command (from
    loop time 0 on a simulated run's clock).
    """
    from hal.types import Pose2D
    from onboard.modes import ModeMachine
    from simulation.lockstep import LockstepRobot
    from wire.command import LocomotionCommand
    from wire.protocol.messages import STOP_COMMAND

    mocap = run.mocap
    t_first, t_last = float(mocap[0, 0]), float(mocap[-1, 0])
    machine = ModeMachine(modes)
    cmds = sorted(run.commands, key=lambda c: c.t)
    start = Pose2D(float(mocap[0, 1]), float(mocap[0, 2]), float(mocap[0, 3]))
    kwargs = {} if step_hook is None else {"step_hook": step_hook}
    with LockstepRobot(robot, rate_hz, **kwargs) as sim:
        sim.reset(start)
        # The gait phase follows loop time: start the clock where the log's clock was.
        sim.ticks = max(round(min(t_first, cmds[0].t) / sim.period), 0) if t_first > 0 else 0
        rows: list[tuple[float, float, float, float]] = []
        k = -1
        armed = False
        while sim.t <= t_last + sim.period:
            now = sim.t
            while k + 1 < len(cmds) and cmds[k + 1].t <= now:
                k += 1
            cmd = cmds[k] if k >= 0 else None
            loco = None
            if cmd is not None:
                loco = (
                    STOP_COMMAND
                    if cmd.stop
                    else LocomotionCommand(cmd.left_m, cmd.right_m, cmd.spine_rad)
                )
            ramped = run.time_base != "sim" or now >= stand_ramp_s
            decision = machine.update(
                now,
                ramped and machine.is_fresh(now, None if cmd is None else cmd.t),
                loco,
                False,
                False,
                None,
                arm=not armed,  # the logged robot walked, so it was armed
            )
            armed = True
            sim.tick(decision.command_to_apply)
            pose = sim.trunk_pose()
            rows.append(
                (
                    sim.t,
                    float(pose.position[0]),
                    float(pose.position[1]),
                    yaw_from_quat(pose.quaternion),
                )
            )
    arr = np.array(rows)
    simulated = np.column_stack(
        [mocap[:, 0]]
        + [np.interp(mocap[:, 0], arr[:, 0], arr[:, i]) for i in (1, 2)]
        + [np.interp(mocap[:, 0], arr[:, 0], np.unwrap(arr[:, 3]))]
    )
    return ReplayResult(compare(mocap, simulated, len(cmds), run.time_base), mocap, simulated)


def plot_replay(result: ReplayResult, out: str, title: str = "") -> None:
    """Logged and simulated trunk paths, in the style of the evaluation plots."""
    from offboard.evaluation import plot_xy

    rms = result.metrics.rms_difference_m * 100
    plot_xy(
        [
            (result.logged[:, 1:3], "logged (mocap)", {"lw": 1.6}),
            (
                result.simulated[:, 1:3],
                f"replayed in simulation (RMS diff {rms:.1f} cm)",
                {"linestyle": "--", "lw": 1.4},
            ),
        ],
        out,
        title,
    )
