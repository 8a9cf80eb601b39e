"""Plain data types exchanged across the driver interface."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from hal.rotations import yaw_from_quat


class DriverState(Enum):
    """Lifecycle states of a driver (see :class:`hal.driver.Driver`)."""

    CLOSED = "closed"  # not connected; open() allowed
    OPEN = "open"  # connected, torque off; read_state(), enable(), close() allowed
    ENABLED = "enabled"  # torque on; write_targets(), read_state(), disable(), close() allowed
    FAULTED = "faulted"  # a fault was detected; torque was disabled; only read_state()/close()


@dataclass(frozen=True)
class JointState:
    """Measured joint positions (rad) and velocities (rad/s) in YAML joint order, with faults.

    ``t`` is the driver's clock: simulation time for ``mujoco``, ``time.monotonic()`` for buses.
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray
    faults: tuple[str, ...] = ()


@dataclass(frozen=True)
class Pose:
    """A rigid-body pose in the world frame: position (m) and unit quaternion (w, x, y, z)."""

    t: float
    position: np.ndarray
    quaternion: np.ndarray

    @property
    def yaw(self) -> float:
        """Heading about world z (rad)."""
        return yaw_from_quat(self.quaternion)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world frame: position (m) and heading yaw about z (rad, CCW from +x).

    Where a simulated episode starts, where the planner believes the robot is.
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @classmethod
    def from_pose(cls, pose: Pose) -> Pose2D:
        """Project a 3-D :class:`Pose` onto the ground plane."""
        return cls(float(pose.position[0]), float(pose.position[1]), float(pose.yaw))


@dataclass(frozen=True)
class MocapSample:
    """One mocap sample of a rigid body: ``t_capture`` on the source's clock (s), ``t_receive``
    local monotonic (s; the simulation's clock for a simulated mocap).

    Position is in metres in the mocap world frame (z up), quaternion is (w, x, y, z). An untracked
    body (occluded, out of view) has ``tracked=False`` (and, from a real source, NaN
    position/quaternion).
    """

    body: str
    t_capture: float
    t_receive: float
    position: np.ndarray
    quaternion: np.ndarray
    tracked: bool = True

    @property
    def yaw(self) -> float:
        """Heading about world z (rad)."""
        return yaw_from_quat(self.quaternion)

    @classmethod
    def untracked(cls, body: str, t_capture: float, t_receive: float) -> MocapSample:
        """A dropout marker for ``body``."""
        nan3, nan4 = np.full(3, np.nan), np.full(4, np.nan)
        return cls(body, t_capture, t_receive, nan3, nan4, tracked=False)


@dataclass
class ClampCounters:
    """How many joint targets the clamp changed, by cause, since the driver was opened."""

    position: int = 0
    rate: int = 0
    per_joint: dict[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        """Targets changed for any reason (a target clamped for both causes counts once)."""
        return sum(self.per_joint.values())


@dataclass(frozen=True)
class BusStats:
    """Diagnostics of one bus (a CAN channel, a serial port) since the driver was opened.

    ``latency_p50_s``/``latency_p99_s``: request-to-reply time over the recent window (None
    before the first reply). ``stray``: frames that were not a reply to an outstanding request
    (foreign traffic, late or duplicate replies). ``error_frames``: bus error reports (CAN error
    frames); ``bus_off``/``error_passive``/``warnings`` count those classes. ``last_error`` is
    the latest problem seen on the bus, as text.
    """

    bus: str
    tx: int = 0
    rx: int = 0
    timeouts: int = 0
    stray: int = 0
    error_frames: int = 0
    bus_off: int = 0
    error_passive: int = 0
    warnings: int = 0
    latency_p50_s: float | None = None
    latency_p99_s: float | None = None
    last_error: str = ""


@dataclass(frozen=True)
class ServoInfo:
    """A servo that answered a bus scan; fields the protocol does not carry are None.

    ``position`` is in the servo's own frame (rad, before calibration).
    """

    servo_id: int
    bus: str
    model_number: int | None = None
    firmware: int | None = None
    position: float | None = None
    voltage: float | None = None
    temperature: float | None = None
