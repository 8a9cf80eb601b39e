"""The ``can`` driver: MIT-mode actuators (Mini Cheetah, CubeMars AK) over python-can.

Each tick sends one command per motor on every configured channel, then collects one reply per
motor within ``reply_timeout``. A missing reply, a reply from an unexpected id, a malformed frame
or a CAN error frame is a fault naming the joint. python-can is imported when the bus is opened.
Configuration: the ``can`` section of the robot's ``buses.yaml`` (docs/drivers.md).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.config import bounded, load_file
from hal.driver import Driver
from hal.drivers.joint_map import JointMap, buses_file
from hal.drivers.mit_protocol import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    MOTOR_MODELS,
    ZERO_POSITION,
    MitCommand,
    MitReply,
    MotorModel,
    pack_command,
    unpack_reply,
)
from hal.errors import ConfigError, DriverIOError, DriverTimeoutError, HalError, LifecycleError
from hal.robot import RobotDescription
from hal.types import DriverState, JointState

log = logging.getLogger(__name__)

REPLY_LENGTHS = (6, 8)  # 6 bytes (Ben Katz firmware); 8 adds temperature and error (CubeMars)


@dataclass(frozen=True)
class CanJointConfig:
    """One joint's actuator: motor model (a key of MOTOR_MODELS), channel and optional gains."""

    model: str
    channel: str
    kp: float | None = bounded(None, 0.0, 500.0)
    kd: float | None = bounded(None, 0.0, 5.0)


@dataclass(frozen=True)
class CanConfig:
    """The ``can`` section of buses.yaml."""

    joints: dict[str, CanJointConfig]
    interface: str = "socketcan"
    bitrate: int = bounded(1_000_000, 10_000, 1_000_000)
    reply_timeout: float = bounded(0.003, 0.0001, 0.5)
    kp: float = bounded(30.0, 0.0, 500.0)
    kd: float = bounded(0.8, 0.0, 5.0)


def load_can_config(robot: RobotDescription, path: str | Path | None = None) -> CanConfig:
    """Load and cross-check the ``can`` section: every joint listed once, every model known."""
    source = Path(path) if path is not None else buses_file(robot)
    cfg = load_file(source, CanConfig, "can")
    missing = [n for n in robot.joint_names if n not in cfg.joints]
    if missing:
        raise ConfigError(
            str(source),
            "can.joints",
            f"joints {missing} have no actuator entry; list all {len(robot.joint_names)}",
        )
    for name, joint in cfg.joints.items():
        if name not in robot.joint_names:
            raise ConfigError(
                str(source), f"can.joints.{name}", f"no joint named {name!r} in {robot.source}"
            )
        if joint.model not in MOTOR_MODELS:
            raise ConfigError(
                str(source),
                f"can.joints.{name}.model",
                f"unknown motor model {joint.model!r}; known: {', '.join(MOTOR_MODELS)}",
            )
    return cfg


@dataclass(frozen=True)
class _Motor:
    index: int
    joint: str
    can_id: int
    channel: str
    model: MotorModel
    kp: float
    kd: float

    def where(self) -> str:
        return f"joint {self.joint!r} (CAN id {self.can_id} on {self.channel})"


class CanDriver(Driver):
    """MIT-mode actuators on one or more CAN channels; joint ids are robot.yaml servo ids."""

    name = "can"

    def __init__(
        self,
        robot: RobotDescription | str = "salamander",
        period: float = 0.005,
        config: CanConfig | str | Path | None = None,
        calibration: Mapping[str, Any] | None = None,
        interface: str | None = None,
        channel_map: Mapping[str, str] | None = None,
        **kw: Any,
    ) -> None:
        super().__init__(robot, period, **kw)
        cfg = config if isinstance(config, CanConfig) else load_can_config(self.robot, config)
        self.config = cfg
        self.interface = interface or cfg.interface
        self.channel_map = dict(channel_map or {})
        self.joint_map = JointMap(self.joint_names, calibration)
        self.motors = tuple(
            _Motor(
                i,
                name,
                self.robot.servo_ids[i],
                cfg.joints[name].channel,
                MOTOR_MODELS[cfg.joints[name].model],
                cfg.kp if cfg.joints[name].kp is None else cfg.joints[name].kp,
                cfg.kd if cfg.joints[name].kd is None else cfg.joints[name].kd,
            )
            for i, name in enumerate(self.joint_names)
        )
        self.channels = tuple(dict.fromkeys(m.channel for m in self.motors))
        self._buses: dict[str, Any] = {}
        self._command = np.zeros(len(self.motors))  # motor frame, rad
        self._position = np.zeros(len(self.motors))
        self._velocity = np.zeros(len(self.motors))
        self._torque = np.zeros(len(self.motors))
        self._stamp = 0.0
        self._fresh = False

    # --- hooks -----------------------------------------------------------------------------
    def _open(self) -> None:
        import can

        try:
            for ch in self.channels:
                self._buses[ch] = can.Bus(
                    interface=self.interface,
                    channel=self.channel_map.get(ch, ch),
                    bitrate=self.config.bitrate,
                )
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            self._shutdown_buses()
            raise DriverIOError(
                f"can driver: cannot open interface {self.interface!r} channel {ch!r}: {exc}; "
                "check the adapter is plugged in and the link is up (ip link set can0 up type can "
                "bitrate 1000000)"
            ) from exc
        try:
            # Exit-motor-mode answers with the motor state and leaves it limp: a presence check.
            self._exchange({m: EXIT_MOTOR_MODE for m in self.motors})
        except HalError:
            self._shutdown_buses()
            raise

    def _enable(self) -> None:
        try:
            self._exchange({m: ENTER_MOTOR_MODE for m in self.motors})
            # Hold where the motors are, so entering motor mode cannot jump to a stale set point.
            self._command = self._position.copy()
            self._exchange(self._command_frames())
        except HalError:
            # The base class only drops torque for faults once ENABLED; enable() is not there yet.
            self._disable()
            raise

    def _disable(self) -> None:
        if not self._buses:
            return
        try:
            self._exchange({m: EXIT_MOTOR_MODE for m in self.motors})
        except HalError as exc:
            # The exit frames were sent; a motor that does not confirm cannot be helped from here.
            log.warning("can driver: exit motor mode not confirmed: %s", exc)

    def _close(self) -> None:
        self._shutdown_buses()

    def _write(self, targets: np.ndarray) -> None:
        self._command = self.joint_map.to_motor(targets)
        self._exchange(self._command_frames())

    def _read(self) -> JointState:
        if not self._fresh:
            if self.state is DriverState.ENABLED:
                frames = self._command_frames()
            else:
                frames = {m: EXIT_MOTOR_MODE for m in self.motors}
            self._exchange(frames)
        self._fresh = False
        return JointState(
            t=self._stamp,
            position=self.joint_map.to_joint(self._position),
            velocity=self.joint_map.velocity_to_joint(self._velocity),
        )

    # --- extra -----------------------------------------------------------------------------
    def set_zero(self, joints: tuple[str, ...]) -> None:
        """Make the present position of ``joints`` the motors' zero (torque must be off)."""
        if self.state is not DriverState.OPEN:
            raise LifecycleError(
                f"can driver: set_zero() needs state open, it is {self.state.value}"
            )
        chosen = [m for m in self.motors if m.joint in joints]
        self._guard(self._exchange, dict.fromkeys(chosen, ZERO_POSITION))

    @property
    def measured_torque(self) -> np.ndarray:
        """Torque (N·m, motor frame) of the last replies, in joint order."""
        return self._torque.copy()

    # --- bus exchange ----------------------------------------------------------------------
    def _command_frames(self) -> dict[_Motor, bytes]:
        return {
            m: pack_command(
                MitCommand(float(self._command[m.index]), 0.0, m.kp, m.kd, 0.0), m.model
            )
            for m in self.motors
        }

    def _exchange(self, frames: dict[_Motor, bytes]) -> None:
        """Send one frame per motor, then collect one reply from each within the timeout."""
        import can

        for bus in self._buses.values():
            while bus.recv(timeout=0.0) is not None:  # drop late replies of an earlier tick
                pass
        pending: dict[str, dict[int, _Motor]] = {ch: {} for ch in self.channels}
        for motor, data in frames.items():
            msg = can.Message(arbitration_id=motor.can_id, data=data, is_extended_id=False)
            try:
                self._buses[motor.channel].send(msg)
            except can.CanError as exc:
                raise DriverIOError(
                    f"can driver: sending to {motor.where()} failed: {exc}; "
                    "check wiring, termination and bitrate"
                ) from exc
            pending[motor.channel][motor.can_id] = motor
        deadline = time.perf_counter() + self.config.reply_timeout
        problems: list[str] = []
        for ch, waiting in pending.items():
            bus = self._buses[ch]
            while waiting:
                left = deadline - time.perf_counter()
                msg = bus.recv(timeout=max(left, 0.0))
                if msg is None:
                    break
                self._take(ch, msg, waiting, problems)
        missing = [m for waiting in pending.values() for m in waiting.values()]
        if missing:
            self._fresh = False
            names = ", ".join(repr(m.joint) for m in missing)
            seen = f"; also seen: {'; '.join(problems)}" if problems else ""
            first = missing[0]
            text = (
                f"can driver: no valid reply from {first.where()} within "
                f"{self.config.reply_timeout * 1e3:.1f} ms (missing: {names}){seen}; "
                "check power, id and wiring of that motor"
            )
            raise (DriverIOError if problems else DriverTimeoutError)(text)
        self._stamp = time.monotonic()
        self._fresh = True

    def _take(self, ch: str, msg: Any, waiting: dict[int, _Motor], problems: list[str]) -> None:
        if msg.is_error_frame:
            problems.append(f"CAN error frame on {ch} (id 0x{msg.arbitration_id:X})")
            return
        data = bytes(msg.data)
        if len(data) not in REPLY_LENGTHS:
            problems.append(
                f"malformed {len(data)}-byte frame on {ch} (id 0x{msg.arbitration_id:X})"
            )
            return
        motor = waiting.pop(data[0], None)
        if motor is None:
            problems.append(f"reply from unexpected motor id {data[0]} on {ch}")
            return
        reply: MitReply = unpack_reply(data, motor.model)
        self._position[motor.index] = reply.position
        self._velocity[motor.index] = reply.velocity
        self._torque[motor.index] = reply.torque

    def _shutdown_buses(self) -> None:
        buses, self._buses = self._buses, {}
        for bus in buses.values():
            bus.shutdown()
