"""The driver base class: lifecycle, validation and clamping around backend hooks.

Lifecycle (ros2_control style), and what each state allows::

    CLOSED --open()--> OPEN --enable()--> ENABLED --disable()--> OPEN --close()--> CLOSED
                                              \\-- fault --> FAULTED --close()--> CLOSED

- ``read_state()``: OPEN, ENABLED, FAULTED.
- ``enable()`` commands nothing but the measured position: the rate limit starts from where the
  joints are, even outside their limits, so the first writes bring such a joint inside at the
  rate limit instead of jumping. ``enable(joints=...)`` turns torque on for those joints only
  (bus drivers; the others stay limp), as ``salamander jog`` does.
- ``write_targets()``: ENABLED only; non-finite targets and absurd ones (beyond ±1e6 rad) are
  refused with the joints named, the rest clamped to the joint limits and the rate limit, counted, and
  only then passed to the backend's ``_write``.
- ``close()``: from any state, idempotent; disables torque first when it is on.

Backends implement the underscore hooks and never see an unclamped target.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from types import TracebackType
from typing import Any

import numpy as np

from hal.clamp import JointClamp
from hal.errors import DriverIOError, HalError, LifecycleError, ServoFaultError
from hal.robot import RobotDescription, load_robot
from hal.types import BusStats, ClampCounters, DriverState, JointState

log = logging.getLogger(__name__)


class Driver(ABC):
    """One robot's joints behind one interface; subclasses talk to a bus or a simulator."""

    #: registry name of the backend (set by subclasses)
    name: str = "base"
    #: whether ``enable(joints=...)`` can leave some joints limp (set by subclasses)
    partial_torque: bool = False

    def __init__(
        self, robot: RobotDescription | str = "salamander", period: float = 0.005, **_: Any
    ) -> None:
        self.robot = robot if isinstance(robot, RobotDescription) else load_robot(robot)
        if not period > 0.0:
            raise ValueError(f"control period must be positive, got {period}")
        self.period = float(period)
        self.joint_names = self.robot.joint_names
        self.clamp = JointClamp(
            self.joint_names, self.robot.lower, self.robot.upper, self.robot.max_speed
        )
        self.counters = ClampCounters(per_joint={n: 0 for n in self.joint_names})
        self.state = DriverState.CLOSED
        self.faults: tuple[str, ...] = ()
        self._last_target: np.ndarray | None = None
        #: which joints get torque on enable (all unless ``enable(joints=...)`` chose some)
        self.torque_mask = np.ones(len(self.joint_names), dtype=bool)

    # --- lifecycle -------------------------------------------------------------------------
    def open(self) -> None:
        """Connect to the servos (or start the simulation); torque stays off."""
        self._require(DriverState.CLOSED, "open")
        self._guard(self._open)
        self.state = DriverState.OPEN

    def enable(self, joints: tuple[str, ...] | list[str] | None = None) -> None:
        """Turn torque on, holding the current measured position.

        ``joints`` (bus drivers only): torque on for these joints alone; the others stay limp.
        """
        self._require(DriverState.OPEN, "enable")
        self.torque_mask = self._mask(joints)
        js = self._guard(self._read)
        if js.faults:
            # A servo that reports an error at start-up must not get torque.
            fault = ServoFaultError(js.faults[0].split(":")[0], "; ".join(js.faults))
            self._fault(fault)
            raise fault
        current = js.position
        try:
            self._enable()
        except (ServoFaultError, DriverIOError) as exc:
            # Some servos may already be on: drop torque on all of them before reporting.
            self.state = DriverState.ENABLED
            self._fault(exc)
            raise
        # Rate limiting starts from where the joints are (not from the nearest limit), so the
        # first write cannot jump, even for a joint resting outside its limits.
        self._last_target = np.asarray(current, dtype=float).copy()
        self.state = DriverState.ENABLED

    def disable(self) -> None:
        """Turn torque off; the joints go limp."""
        self._require(DriverState.ENABLED, "disable")
        self._guard(self._disable)
        self.state = DriverState.OPEN

    def close(self) -> None:
        """Disable torque if needed and disconnect; safe to call in any state, more than once."""
        if self.state is DriverState.CLOSED:
            return
        try:
            if self.state in (DriverState.ENABLED, DriverState.FAULTED):
                try:
                    self._disable()
                except HalError as exc:
                    log.warning("%s: disabling torque on close failed: %s", self.name, exc)
        finally:
            try:
                self._close()
            finally:
                self.state = DriverState.CLOSED
                self._last_target = None

    def __enter__(self) -> Driver:
        if self.state is DriverState.CLOSED:
            self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # --- I/O -------------------------------------------------------------------------------
    def write_targets(self, targets: np.ndarray, dt: float | None = None) -> np.ndarray:
        """Validate, clamp and send joint position targets (rad, joint order); returns what was sent.

        ``dt`` is the time since the previous write (default: the control period); a real-time
        loop passes its measured period so a late tick may move as far as the servo could. It
        is capped at two periods, so a stall never licenses a jump.
        """
        if self.state is not DriverState.ENABLED:
            self._require(DriverState.ENABLED, "write_targets")
        step_dt = self.period if dt is None or not dt > 0.0 else min(dt, 2.0 * self.period)
        # A fresh array per write: callers keep what was sent, and the next write's clamp reads
        # this one as its previous target.
        sent = np.empty(len(self.joint_names))
        clamp = self.clamp
        if clamp.limit(targets, self._last_target, step_dt, sent):
            pos, rate = clamp.position_clamped, clamp.rate_clamped
            self.counters.position += int(np.count_nonzero(pos))
            self.counters.rate += int(np.count_nonzero(rate))
            for i in np.flatnonzero(pos | rate):
                self.counters.per_joint[self.joint_names[i]] += 1
        self._guard(self._write, sent)
        self._last_target = sent
        return sent

    def read_state(self) -> JointState:
        """Measured joint positions and velocities; faults reported by the servos."""
        if self.state is DriverState.CLOSED:
            raise LifecycleError(f"{self.name} driver: read_state() needs open(); it is closed")
        js = self._guard(self._read) if self.state is not DriverState.FAULTED else self._read()
        if js.faults and self.state is DriverState.ENABLED:
            self._fault(ServoFaultError(js.faults[0].split(":")[0], "; ".join(js.faults)))
        return js

    def bus_stats(self) -> dict[str, BusStats]:
        """Per-bus diagnostics (tx/rx, latency, timeouts, stray frames, errors); {} without a bus."""
        return {}

    @property
    def last_target(self) -> np.ndarray | None:
        """The last target sent to the backend (after clamping), or None before the first."""
        return None if self._last_target is None else self._last_target.copy()

    # --- helpers ---------------------------------------------------------------------------
    def _mask(self, joints: tuple[str, ...] | list[str] | None) -> np.ndarray:
        if joints is None:
            return np.ones(len(self.joint_names), dtype=bool)
        if not self.partial_torque:
            raise LifecycleError(
                f"{self.name} driver: torque on for some joints only is not supported; "
                "use a bus driver (can, dynamixel)"
            )
        unknown = [j for j in joints if j not in self.joint_names]
        if unknown:
            raise LifecycleError(
                f"{self.name} driver: unknown joint(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(self.joint_names)}"
            )
        return np.array([n in joints for n in self.joint_names])

    def _require(self, state: DriverState, action: str) -> None:
        if self.state is not state:
            hint = {
                DriverState.CLOSED: "call open() first",
                DriverState.OPEN: "call enable() first"
                if state is DriverState.ENABLED
                else "it is already open",
                DriverState.ENABLED: "it is already enabled"
                if action == "enable"
                else "call disable() first",
                DriverState.FAULTED: "the driver faulted; close() and open() again",
            }[self.state]
            raise LifecycleError(
                f"{self.name} driver: {action}() needs state {state.value}, "
                f"but it is {self.state.value}; {hint}"
            )

    def _guard(self, fn: Any, *args: Any) -> Any:
        try:
            return fn(*args)
        except (ServoFaultError, DriverIOError) as exc:
            self._fault(exc)
            raise

    def _fault(self, exc: HalError) -> None:
        """Latch a fault: record it, try to drop torque, refuse further writes."""
        self.faults = (*self.faults, str(exc))
        if self.state is DriverState.ENABLED:
            try:
                self._disable()
            except HalError as err:
                log.error("%s: could not disable torque after fault: %s", self.name, err)
        if self.state is not DriverState.CLOSED:
            self.state = DriverState.FAULTED

    # --- backend hooks ---------------------------------------------------------------------
    @abstractmethod
    def _open(self) -> None:
        """Connect; raise DriverIOError on failure."""

    @abstractmethod
    def _enable(self) -> None:
        """Torque on."""

    @abstractmethod
    def _disable(self) -> None:
        """Torque off."""

    @abstractmethod
    def _close(self) -> None:
        """Disconnect and release resources."""

    @abstractmethod
    def _write(self, targets: np.ndarray) -> None:
        """Send clamped targets (rad, joint order)."""

    @abstractmethod
    def _read(self) -> JointState:
        """Return measured joint state (rad, rad/s, joint order)."""
