"""The onboard controller driving the simulated robot in lockstep: one tick = one control period.

Shared by `salamander walk`, `salamander eval`, training and the tests, so all of them run the same
low-level code as the robot. Time is the tick count times the period: no wall clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hal.robot import RobotDescription, load_robot
from hal.types import Pose
from onboard.locomotion.command import LocomotionCommand
from onboard.locomotion.config import LocomotionConfig
from onboard.locomotion.controller import LocomotionController
from onboard.locomotion.kinematics import LEG_ORDER
from onboard.walk_metrics import polygon_margin, support_margin

CCW_LEGS = ("LF", "LH", "RH", "RF")


@dataclass(frozen=True)
class StartPose:
    """Where an episode starts: trunk position (m) and heading (rad) in the world frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


class LockstepRobot:
    """LocomotionController + MujocoDriver in lockstep (the fake driver advances one period per write)."""

    def __init__(
        self,
        robot: RobotDescription | str = "salamander",
        rate_hz: float = 200.0,
        locomotion: LocomotionConfig | None = None,
        **driver_kwargs: Any,
    ) -> None:
        from hal.drivers.mujoco import MujocoDriver  # simulation only; the robot never imports it

        self.robot = robot if isinstance(robot, RobotDescription) else load_robot(robot)
        if not 1.0 <= rate_hz <= 2000.0:
            raise ValueError(f"control rate {rate_hz} Hz is out of range; allowed [1, 2000] Hz")
        self.period = 1.0 / rate_hz
        self.controller = LocomotionController(self.robot, locomotion)
        self.driver = MujocoDriver(self.robot, self.period, mode="lockstep", **driver_kwargs)
        self.driver.open()
        self.driver.enable()
        self.ticks = 0

    @property
    def t(self) -> float:
        """Controller time (s): ticks times the period."""
        return self.ticks * self.period

    def reset(self, start: StartPose | None = None) -> None:
        """Back to the home keyframe at ``start``, controller and clock reset."""
        if start is None:
            self.driver.reset()
        else:
            self.driver.reset(pose=(start.x, start.y, start.yaw))
        self.controller.reset(self.driver.read_state().position)
        self.ticks = 0

    def tick(self, cmd: LocomotionCommand) -> np.ndarray:
        """Run the controller for this tick and advance the simulation one period."""
        q = self.controller.step(self.t, cmd)
        sent = self.driver.write_targets(q)
        self.ticks += 1
        return sent

    def run(self, cmd: LocomotionCommand, seconds: float) -> None:
        """Hold ``cmd`` for ``seconds`` of simulated time."""
        for _ in range(round(seconds / self.period)):
            self.tick(cmd)

    def trunk_pose(self) -> Pose:
        """World pose of the trunk (the mocap mock publishes this)."""
        return self.driver.trunk_pose()

    def stance_margin(self) -> float:
        """CoM margin (m) inside the polygon of the feet in stance (per the gait schedule), from
        the simulated foot and CoM positions; negative outside."""
        feet = self.driver.foot_positions()
        com = self.driver.com()
        stance = dict(zip(LEG_ORDER, self.controller.status.stance.tolist(), strict=True))
        # Feet in counter-clockwise order around the body; with at most one foot lifted the
        # polygon stays convex, so no hull is needed on this per-tick path.
        poly = [(float(feet[leg][0]), float(feet[leg][1])) for leg in CCW_LEGS if stance[leg]]
        return polygon_margin(float(com[0]), float(com[1]), poly)

    def contact_margin(self) -> float:
        """CoM margin (m) inside the polygon of the feet physically touching the floor."""
        feet = self.driver.foot_positions()
        touching = self.driver.foot_contacts()
        return support_margin(self.driver.com(), [feet[leg] for leg in LEG_ORDER if touching[leg]])

    def close(self) -> None:
        """Close the driver (torque off)."""
        self.driver.close()

    def __enter__(self) -> LockstepRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
