"""Fixtures of the bus-driver unit tests: the robot, and a check that no thread is left behind."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from hal.robot import RobotDescription, load_robot


@pytest.fixture(scope="session")
def robot() -> RobotDescription:
    """The salamander description, loaded once."""
    return load_robot("salamander")


@pytest.fixture(autouse=True)
def no_thread_leak() -> Iterator[None]:
    """Every test must stop the emulator threads it started."""
    before = set(threading.enumerate())
    yield
    leaked = [t.name for t in threading.enumerate() if t not in before and t.is_alive()]
    assert not leaked, f"test left threads running: {leaked}"
