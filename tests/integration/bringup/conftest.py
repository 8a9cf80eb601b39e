"""Fixtures of the bring-up tool tests: those of the driver tests (the robot, no thread left)."""

from tests.unit.drivers.conftest import no_thread_leak, robot  # noqa: F401 (re-exported fixtures)
