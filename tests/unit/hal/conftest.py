"""Shared fixtures of the HAL tests: the robot description, and a check that nothing leaks."""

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
    """Every test must join the threads it started (python-can's leak-fixture pattern)."""
    before = set(threading.enumerate())
    yield
    leaked = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    assert not leaked, f"test left threads running: {[t.name for t in leaked]}"
