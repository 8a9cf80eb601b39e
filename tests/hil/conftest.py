"""Fixtures of the hardware-in-the-loop tests: a rig whose teardown asserts no process is left."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from simulation.processes import Child
from tests.hil.rig import Rig, group_alive


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    """A rig whose teardown kills every process group it started and checks none is left."""
    children: list[Child] = []
    r = Rig(tmp_path, children)
    try:
        yield r
    finally:
        try:
            r.close()
        finally:  # the processes are stopped even if closing the rig's session fails
            for child in reversed(children):
                child.signal(signal.SIGCONT)  # a frozen offboard must be able to die
                child.stop(timeout=5.0)
        left = [c.name for c in children if c.proc.poll() is None or group_alive(c.pid)]
        assert not left, f"processes left running: {left}"
