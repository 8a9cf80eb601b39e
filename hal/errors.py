"""The HAL error tree: every message names the thing that failed and how to fix it."""

from __future__ import annotations


class HalError(Exception):
    """Base class of every error raised by the hardware abstraction layer."""


class UnknownDriverError(HalError, KeyError):
    """A driver name that is not registered; the message lists the registered names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class LifecycleError(HalError, RuntimeError):
    """A driver method was called in a lifecycle state that does not allow it."""


class TargetError(HalError, ValueError):
    """A joint target was refused before reaching the backend (non-finite, wrong shape)."""


class DriverIOError(HalError, IOError):
    """Communication with the servos or the simulator failed."""


class DriverTimeoutError(DriverIOError, TimeoutError):
    """A servo or bus did not answer in time."""


class ServoFaultError(HalError):
    """A servo reported an error status; ``joint`` names it."""

    def __init__(self, joint: str, problem: str) -> None:
        self.joint = joint
        super().__init__(f"servo fault on joint {joint!r}: {problem}")
