"""The closed loop in lockstep: the high-level step driving the simulated robot (eval, training).

Each control period the mocap mock's newest delivered frame goes through the
:class:`~offboard.step.HighLevelStep` the offboard service runs (fusion, path tracker,
supervisor, controller), and the command it returns walks the lockstep robot for one period
while the mocap mock samples the true trunk pose.
"""

from __future__ import annotations

import math

import numpy as np

from hal.rotations import quat_to_rpy
from hal.types import MocapSample, Pose2D
from offboard.step import HighLevelStep, StepResult
from simulation.lockstep import LockstepRobot
from simulation.mocap_stream import MocapMock
from wire.command import LocomotionCommand

FALL_ANGLE = math.radians(30.0)


class HighLevelLoop:
    """Lockstep robot + mocap mock + high-level step, advanced one control period per command."""

    def __init__(self, sim: LockstepRobot, highlevel: HighLevelStep, mocap: MocapMock) -> None:
        self.sim = sim
        self.highlevel = highlevel
        self.path = highlevel.path
        self.mocap = mocap
        self.period = highlevel.period
        self.n_ll = max(1, round(self.period / sim.period))
        self.last_xy = np.zeros(2)
        self._sample: MocapSample | None = None
        self._pose = None

    def reset(self, start: Pose2D) -> None:
        """Robot at ``start``, step and mocap cleared, no sample yet."""
        self.sim.reset(start)
        self.highlevel.reset()
        self.mocap.reset(0.0)
        self._sample = None
        self.last_xy = np.array((start.x, start.y))

    def step(self, force_stop: bool = False) -> StepResult:
        """The high-level step now, on the newest mocap frame delivered by now."""
        t = self.sim.t
        frames = self.mocap.ready(t)
        if frames:
            self._sample = frames[-1]  # the newest, as a service's source keeps it
        return self.highlevel.step(t, self._sample, force_stop=force_stop)

    def advance(self, cmd: LocomotionCommand, trajectory: list | None = None) -> str | None:
        """Walk one control period with ``cmd``; "fell" if the robot fell, else None.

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
        """After the period's last tick: "fell" if the trunk tilted past 30 degrees, else None.

        Leaving the corridor is the supervisor's to judge, on the measured pose, in :meth:`step`.
        """
        pose = self._pose
        self.last_xy = np.array((float(pose.position[0]), float(pose.position[1])))
        roll, pitch, _ = quat_to_rpy(pose.quaternion)
        if abs(roll) > FALL_ANGLE or abs(pitch) > FALL_ANGLE:
            return "fell"
        return None
