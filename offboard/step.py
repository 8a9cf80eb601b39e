"""The high-level step: mocap sample -> fusion -> path tracker -> supervisor -> controller -> command.

Pure: time is an argument, the newest mocap sample and what is known of the onboard are inputs,
the command to send is the output; no I/O, no clock. `salamander eval` and the training env run it
once per control period in lockstep (:mod:`offboard.closed_loop`); the offboard service runs it
every command tick and adds only transport and clocks (:mod:`offboard.service`). So the policy is
trained and evaluated behind the same fusion, corridor rule and supervisor it runs behind on the
robot.

One call is one command tick. Every ``commands_per_period`` ticks (and whenever there is no
walking decision) the tracker and the controller run on the fused pose; in between the decision
is resent. The corridor is checked on the robot's projection onto the path segments around the
window's first point (the controllers' local projection), so a self-crossing path never snaps to
its other branch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hal.types import Pose2D
from offboard.config import OffboardConfig
from offboard.controllers.base import ControlInput, Controller
from offboard.fusion import FusedPose, PoseFusion
from offboard.mocap.base import MocapSample
from offboard.paths import Path2D
from offboard.supervisor import Supervisor, Verdict
from offboard.tracker import PathTracker, TrackingStep
from wire.command import STOP, LocomotionCommand
from wire.protocol import Mode


@dataclass(frozen=True)
class OnboardView:
    """What the planner knows of the onboard at one step.

    ``heartbeat_age_s``: since its last valid heartbeat (None: never heard); ``mode`` and
    ``armed`` from its newest State (``mode`` None: no State yet); ``arm_requests``: operators'
    ARM requests seen so far (a running count).
    """

    heartbeat_age_s: float | None
    mode: Mode | None = None
    armed: bool = True
    arm_requests: int = 0


#: The onboard of a lockstep simulation: in the same process, always heard, armed and walking.
LOCKSTEP_ONBOARD = OnboardView(0.0, Mode.WALK, True, 0)


@dataclass(frozen=True)
class StepResult:
    """One tick's outcome: the command to send and what it was decided from.

    ``command`` is the walking decision when ``walking``, else STOP (``verdict.cause`` says why;
    ``ok`` when the caller forced the stop). ``tracking`` is the newest tracker step (from this
    tick when ``tracked``); ``decided`` is true when the controller ran this tick.
    """

    command: LocomotionCommand
    walking: bool
    verdict: Verdict
    fused: FusedPose
    pose: Pose2D | None
    tracking: TrackingStep | None
    tracked: bool
    decided: bool
    cross_track_m: float | None


class HighLevelStep:
    """Fusion, path tracker, supervisor and controller for one path, stepped one tick at a time."""

    def __init__(
        self,
        path: Path2D,
        tracker: PathTracker,
        fusion: PoseFusion,
        supervisor: Supervisor,
        controller: Controller,
        control_period_s: float,
        commands_per_period: int = 1,
    ) -> None:
        if commands_per_period < 1:
            raise ValueError(f"commands_per_period must be >= 1, got {commands_per_period}")
        self.path = path
        self.tracker = tracker
        self.fusion = fusion
        self.supervisor = supervisor
        self.controller = controller
        self.period = control_period_s
        self.commands_per_period = commands_per_period
        self.reset()

    @classmethod
    def from_config(
        cls,
        path: Path2D,
        controller: Controller,
        cfg: OffboardConfig,
        commands_per_period: int | None = None,
        integral: bool | None = None,
    ) -> HighLevelStep:
        """The step of the offboard config (its ``offboard:`` section) for ``controller``.

        The observation carries the integral terms as ``integral`` says, else as the controller
        needs (:attr:`Controller.observation_integral`), else as the planner config says.
        ``commands_per_period`` defaults to the section's (lockstep runs use 1).
        """
        section = cfg.offboard
        tracker = PathTracker.for_controller(path, cfg.highlevel, controller, integral)
        return cls(
            path,
            tracker,
            PoseFusion(section.fusion),
            Supervisor(section.supervisor, section.recovery),
            controller,
            cfg.loop.control_period_s,
            section.commands_per_period if commands_per_period is None else commands_per_period,
        )

    def reset(self) -> None:
        """A new run from the start of the path: tracker, fusion, latches, controller, counters."""
        self.tracker.reset()
        self.fusion.reset()
        self.supervisor.reset()
        self.controller.reset()
        self._ticks = 0
        self._cmd: LocomotionCommand | None = None  # the walking decision (None: decide next)
        self._tracking: TrackingStep | None = None
        self._cross_track: float | None = None
        self.completed = False
        self.commands_walk = 0
        self.commands_stop = 0
        self.stops_by_cause: dict[str, int] = {}

    @property
    def tracking(self) -> TrackingStep | None:
        """The newest tracker step (None before the first pose)."""
        return self._tracking

    @property
    def cross_track_m(self) -> float | None:
        """Cross-track error (m, left +) of the newest tracked pose, None before one."""
        return self._cross_track

    def step(
        self,
        now: float,
        sample: MocapSample | None,
        onboard: OnboardView = LOCKSTEP_ONBOARD,
        force_stop: bool = False,
    ) -> StepResult:
        """One tick at time ``now`` (s) with the newest mocap ``sample`` (None: none yet).

        ``force_stop`` sends STOP whatever the verdict (e.g. the hold before a service exits).
        """
        control = self._ticks % self.commands_per_period == 0 or self._cmd is None
        self._ticks += 1
        fused = self.fusion.step(sample, now)
        pose = Pose2D(fused.x, fused.y, fused.yaw) if fused.valid else None
        tracked = control and pose is not None
        if pose is not None and tracked:
            self._track(pose)
        cmd = self._cmd
        stride = max(abs(cmd.left), abs(cmd.right)) if cmd is not None else 0.0
        verdict = self.supervisor.check(
            now,
            fused.age_s if fused.valid else None,
            onboard.heartbeat_age_s,
            self._cross_track,
            self.completed,
            measured_xy=self.fusion.measured_xy if fused.valid else None,
            stride_m=stride if onboard.mode is Mode.WALK else 0.0,
            onboard_mode=onboard.mode,
            onboard_armed=onboard.armed,
            arm_requests=onboard.arm_requests,
        )
        tracking = self._tracking
        walk = verdict.ok and not force_stop and pose is not None and tracking is not None
        decided = walk and (control or cmd is None)
        if decided:
            cmd = self.controller.act(
                ControlInput(
                    now,
                    pose,  # type: ignore[arg-type]
                    tracking.window_robot,  # type: ignore[union-attr]
                    tracking.observation,  # type: ignore[union-attr]
                    self.path,
                    tracking.index,  # type: ignore[union-attr]
                    self.period,
                )
            )
        if walk:
            self._cmd = cmd
            self.commands_walk += 1
        else:
            self._cmd = cmd = None  # after a stop, resume with a fresh decision
            self.commands_stop += 1
            self.stops_by_cause[verdict.cause] = self.stops_by_cause.get(verdict.cause, 0) + 1
        return StepResult(
            STOP if cmd is None else cmd,
            walk,
            verdict,
            fused,
            pose,
            tracking,
            tracked,
            decided,
            self._cross_track,
        )

    def _track(self, pose: Pose2D) -> None:
        tracking = self.tracker.step(pose)
        self._tracking = tracking
        self._cross_track = tracking.cross_track
        self.completed = self.completed or tracking.completed

    def figures(self) -> dict[str, Any]:
        """The high-level loop's counters, as `salamander eval --json` and the service report them."""
        fc = self.fusion.counters
        last = self.supervisor.last
        return {
            "commands_walk": self.commands_walk,
            "commands_stop": self.commands_stop,
            "stops_by_cause": dict(self.stops_by_cause),
            "fusion": {
                "accepted": fc.accepted,
                "rejected_speed": fc.rejected_speed,
                "rejected_yaw": fc.rejected_yaw,
                "dropouts": fc.dropouts,
            },
            "supervisor": {
                "cause": last.cause,
                "reason": last.reason,
                "latched": last.latched,
                "latched_at_s": self.supervisor.latched_at,
            },
        }
