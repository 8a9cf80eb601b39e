"""One high-level period of the closed loop in lockstep: what eval and training both run.

Mocap frames due by now update the measured pose, the path tracker turns it into window,
observation and reward, and one command walks the lockstep robot for one control period while the
mocap mock samples the true trunk pose.
"""

from __future__ import annotations

import math

import numpy as np

from hal.rotations import quat_to_rpy, yaw_from_quat
from offboard.geometry import Pose2D
from offboard.paths import Path2D
from offboard.tracker import PathTracker, TrackingStep
from simulation.lockstep import LockstepRobot, StartPose
from simulation.mocap_stream import MocapMock
from wire.command import LocomotionCommand

FALL_ANGLE = math.radians(30.0)


class HighLevelLoop:
    """Lockstep robot + mocap mock + path tracker, advanced one control period per command."""

    def __init__(
        self,
        sim: LockstepRobot,
        path: Path2D,
        tracker: PathTracker,
        mocap: MocapMock,
        control_period_s: float,
        corridor_m: float,
    ) -> None:
        self.sim = sim
        self.path = path
        self.tracker = tracker
        self.mocap = mocap
        self.period = control_period_s
        self.n_ll = max(1, round(control_period_s / sim.period))
        self.corridor_m = corridor_m
        self.measured: Pose2D | None = None
        self.last_xy = np.zeros(2)
        self._pose = None

    def reset(self, start: StartPose) -> None:
        """Robot at ``start``, tracker and mocap cleared, no measured pose yet."""
        self.sim.reset(start)
        self.tracker.reset()
        self.mocap.reset(0.0)
        self.measured = None
        self.last_xy = np.array((start.x, start.y))

    def observe(self) -> TrackingStep | None:
        """Take the mocap frames due now; the tracker step for the newest pose (None: no pose yet)."""
        for frame in self.mocap.ready(self.sim.t):
            if frame.tracked:
                self.measured = Pose2D(
                    float(frame.position[0]),
                    float(frame.position[1]),
                    yaw_from_quat(frame.quaternion),
                )
        if self.measured is None:
            return None
        return self.tracker.step(self.measured)

    def advance(self, cmd: LocomotionCommand, trajectory: list | None = None) -> str | None:
        """Walk one control period with ``cmd``; the failure ("fell", "left the corridor") or None.

        ``trajectory``, if given, receives the true trunk (x, y) of every tick.
        """
        for i in range(self.n_ll):
            self.sim.tick(cmd)
            self.after_tick(i, trajectory)
        return self.end_period()

    def after_tick(self, i: int, trajectory: list | None = None) -> None:
        """The mocap's part of tick ``i`` (0 .. n_ll - 1) of the period, after the robot ticked
        (:meth:`advance` in pieces, for a batch that ticks several robots at once)."""
        sim, mocap = self.sim, self.mocap
        # The pose costs a kinematics pass: only read it when something uses it.
        if trajectory is None and i != self.n_ll - 1 and not mocap.due(sim.t):
            return
        pose = sim.trunk_pose()
        mocap.capture(sim.t, pose)
        if trajectory is not None:
            trajectory.append((float(pose.position[0]), float(pose.position[1])))
        self._pose = pose

    def end_period(self) -> str | None:
        """After the period's last tick: the failure ("fell", "left the corridor") or None."""
        pose = self._pose
        self.last_xy = np.array((float(pose.position[0]), float(pose.position[1])))
        roll, pitch, _ = quat_to_rpy(pose.quaternion)
        if abs(roll) > FALL_ANGLE or abs(pitch) > FALL_ANGLE:
            return "fell"
        if abs(self.path.cross_track(self.last_xy)) > self.corridor_m:
            return "left the corridor"
        return None
