"""Shared fixture: the leg kinematics of the robot (compiled once)."""

from __future__ import annotations

import pytest

from hal.robot import RobotDescription
from onboard.locomotion.kinematics import LegKinematics


@pytest.fixture(scope="session")
def kin(robot: RobotDescription) -> LegKinematics:
    return LegKinematics(robot)
