"""Shared fixtures: the robot description and its leg kinematics (compiled once)."""

from __future__ import annotations

import pytest

from hal.robot import RobotDescription, load_robot
from onboard.locomotion.kinematics import LegKinematics


@pytest.fixture(scope="session")
def robot() -> RobotDescription:
    return load_robot()


@pytest.fixture(scope="session")
def kin(robot: RobotDescription) -> LegKinematics:
    return LegKinematics(robot)
