"""Fixtures of the driver contract suite: a rig factory whose teardown checks for leaks.

Teardown closes every driver and emulator, then asserts that the emulators' pty fds are closed
(the suite's leak check in tests/conftest.py asserts that no thread is left running).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import pytest

from hal.robot import RobotDescription
from tests.contract.rigs import BUILDERS, Rig


@pytest.fixture
def make_rig(robot: RobotDescription) -> Iterator[Callable[[str], Rig]]:
    """Factory of rigs by driver name; tears them down and checks for leaks afterwards."""
    rigs: list[Rig] = []

    def make(name: str) -> Rig:
        rig = BUILDERS[name](robot)
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.driver.close()
        for stop in rig.teardown:
            stop()
    for rig in rigs:
        for fd in rig.fds:
            with pytest.raises(OSError):
                os.fstat(fd)
