"""The closed loop in lockstep: the high-level step driving the simulated robot (eval, training).

Each control period the mocap mock's newest delivered frame goes through the
:class:`~offboard.step.HighLevelStep` the offboard service runs (fusion, path tracker,
supervisor, controller), and the command it returns walks the lockstep robot for one period
while the mocap mock samples the true trunk pose.
"""

from __future__ import annotations

import math

import numpy as np

from hal.types import MocapSample, Pose2D
from offboard.step import HighLevelStep, StepResult
from simulation.lockstep import LockstepRobot
from simulation.mocap_stream import MocapMock
from wire.command import LocomotionCommand

FALL_ANGLE = math.radians(30.0)


class HighLevelLoop:
    """Lockstep robot + mocap mock + high-level step, advanced one control period per command.

    A period's controller ticks run ahead of its physics (the controller is open loop), and the
    lockstep robot then walks them in one call, reading the true trunk pose only at the ticks
    where the mocap takes a frame and at the period's last tick (the fall check).
    """

    def __init__(self, sim: LockstepRobot, highlevel: HighLevelStep, mocap: MocapMock) -> None:
        self.sim = sim
        self.highlevel = highlevel
        self.path = highlevel.path
        self.mocap = mocap
        self.period = highlevel.period
        self.n_ll = max(1, round(self.period / sim.period))
        self.last_xy = np.zeros(2)
        self._sample: MocapSample | None = None
        self._xpos = np.zeros((self.n_ll, 3))
        self._xmat = np.zeros((self.n_ll, 9))
        self._after = np.arange(1, self.n_ll + 1)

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
        frame = self.mocap.newest(t)
        if frame is not None:
            self._sample = frame  # the newest, as a service's source keeps it
        return self.highlevel.step(t, self._sample, force_stop=force_stop)

    def advance(self, cmd: LocomotionCommand, trajectory: list | None = None) -> str | None:
        """Walk one control period with ``cmd``; "fell" if the robot fell, else None.

        ``trajectory``, if given, receives the true trunk (x, y) of every tick.
        """
        return self.walk(self.sim.plan(cmd, self.n_ll), trajectory)

    def walk(self, targets: np.ndarray, trajectory: list | None = None) -> str | None:
        """:meth:`advance` with the period's controller targets (n_ll, joints) planned already
        (a batch plans several robots' periods in one call)."""
        sim = self.sim
        times = (sim.ticks + self._after) * sim.period  # sim.t after each tick
        read = self.mocap.due_at(times)
        if trajectory is not None:
            read[:] = True
        read[-1] = True  # the fall check's pose
        sim.walk(targets, read, self._xpos, self._xmat)
        # The mock takes the due rows only (the others may be stale), and converts a frame's
        # rotation to a quaternion only if the frame is ever handed out.
        self.mocap.capture_matrices(times, self._xpos, self._xmat)
        if trajectory is not None:
            trajectory.extend((float(x), float(y)) for x, y in self._xpos[:, :2].tolist())
        return self.end_period()

    def end_period(self) -> str | None:
        """After the period's last tick: "fell" if the trunk tilted past 30 degrees, else None.

        Leaving the corridor is the supervisor's to judge, on the measured pose, in :meth:`step`.
        """
        xpos = self._xpos[-1].tolist()
        self.last_xy = np.array(xpos[:2])
        # Roll and pitch (as quat_to_rpy gives them) from the rotation's last row, read already.
        r20, r21, r22 = self._xmat[-1, 6:].tolist()
        roll = math.atan2(r21, r22)
        pitch = math.asin(max(-1.0, min(1.0, -r20)))
        if abs(roll) > FALL_ANGLE or abs(pitch) > FALL_ANGLE:
            return "fell"
        return None
