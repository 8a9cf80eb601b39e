"""The ``can`` driver: MIT-mode actuators (Mini Cheetah, CubeMars AK) over python-can.

Each tick sends one command per motor on every configured channel, then collects one reply per
motor within ``reply_timeout``. MIT-mode firmware answers on the host's CAN id (``reply_id`` of
the channel, default 0) with a 6-byte frame whose first byte is the motor id. Only such a frame,
for a motor with a request outstanding this tick, becomes state; anything else on the bus is
counted per channel as stray. A motor whose reply does not come in time is a timeout naming its
joint, whatever else flows. SocketCAN is asked for error frames (all classes); they are decoded
and counted, and a bus-off (or python-can reporting the bus in ERROR state) faults the driver
naming the channel. python-can is imported when the bus is opened. Configuration: the ``can``
section of the robot's ``buses.yaml`` (docs/drivers.md).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.bus_stats import BusCounters
from hal.driver import Driver
from hal.drivers.can_errors import decode_error_frame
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
from hal.errors import DriverIOError, DriverTimeoutError, HalError, LifecycleError
from hal.robot import RobotDescription
from hal.types import BusStats, DriverState, JointState, ServoInfo
from typedconfig import ConfigError, bounded, load_file

log = logging.getLogger(__name__)

REPLY_LENGTHS = (6, 8)  # 6 bytes (Ben Katz firmware); 8 adds temperature and error (CubeMars)
MAX_STANDARD_ID = 0x7FF


@dataclass(frozen=True)
class CanJointConfig:
    """One joint's actuator: motor model (a key of MOTOR_MODELS), channel and optional gains."""

    model: str
    channel: str
    kp: float | None = bounded(None, 0.0, 500.0)
    kd: float | None = bounded(None, 0.0, 5.0)


@dataclass(frozen=True)
class CanChannelConfig:
    """One channel: the CAN id the motors reply on (the host's id in their firmware)."""

    reply_id: int = bounded(0, 0, MAX_STANDARD_ID)


@dataclass(frozen=True)
class CanConfig:
    """The ``can`` section of buses.yaml."""

    joints: dict[str, CanJointConfig]
    channels: dict[str, CanChannelConfig] = bounded({})
    reply_length: int = bounded(6, 6, 8)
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
    used = {j.channel for j in cfg.joints.values()}
    for ch in cfg.channels:
        if ch not in used:
            raise ConfigError(
                str(source),
                f"can.channels.{ch}",
                f"no joint is on channel {ch!r}; channels in use: {', '.join(sorted(used))}",
            )
    if cfg.reply_length not in REPLY_LENGTHS:
        raise ConfigError(
            str(source),
            "can.reply_length",
            f"{cfg.reply_length} bytes is not an MIT-mode reply; allowed {REPLY_LENGTHS}",
        )
    return cfg


def check_motor_ranges(
    robot: RobotDescription, cfg: CanConfig, joint_map: JointMap, source: str
) -> None:
    """Refuse a calibration or gain that the motors' MIT-mode ranges cannot carry.

    The position field spans ``[-p_max, p_max]`` in the motor frame: joint limits that map
    outside it would saturate silently. Gains must fit the model's kp/kd fields.
    """
    lo, hi = joint_map.motor_range(robot.lower, robot.upper)
    for i, name in enumerate(robot.joint_names):
        model = MOTOR_MODELS[cfg.joints[name].model]
        if lo[i] < -model.p_max or hi[i] > model.p_max:
            raise ConfigError(
                source,
                f"calibration of {name}",
                f"direction {joint_map.direction[i]:+.0f}, offset {joint_map.offset[i]:.4g} rad "
                f"and limits [{robot.lower[i]:.4g}, {robot.upper[i]:.4g}] rad put motor "
                f"positions at [{lo[i]:.4g}, {hi[i]:.4g}] rad, outside the {model.name} "
                f"range [-{model.p_max:g}, {model.p_max:g}]; re-zero the motor "
                "(CanDriver.set_zero) or recalibrate",
            )
        joint = cfg.joints[name]
        kp = cfg.kp if joint.kp is None else joint.kp
        kd = cfg.kd if joint.kd is None else joint.kd
        if kp > model.kp_max or kd > model.kd_max:
            raise ConfigError(
                source,
                f"can.joints.{name}",
                f"gains kp {kp:g}, kd {kd:g} exceed the {model.name} ranges "
                f"[0, {model.kp_max:g}], [0, {model.kd_max:g}]",
            )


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
    partial_torque = True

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
        source = str(config) if isinstance(config, str | Path) else str(buses_file(self.robot))
        check_motor_ranges(self.robot, cfg, self.joint_map, source)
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
        self.reply_ids = {
            ch: cfg.channels.get(ch, CanChannelConfig()).reply_id for ch in self.channels
        }
        self._counters = {ch: BusCounters(ch) for ch in self.channels}
        self._bus_off: dict[str, str] = {}
        self._buses: dict[str, Any] = {}
        self._command = np.zeros(len(self.motors))  # motor frame, rad
        self._position = np.zeros(len(self.motors))
        self._velocity = np.zeros(len(self.motors))
        self._torque = np.zeros(len(self.motors))
        self._stamp = 0.0
        self._fresh = False

    # --- hooks -----------------------------------------------------------------------------
    def _open(self) -> None:
        self._open_buses()
        try:
            # Exit-motor-mode answers with the motor state and leaves it limp: a presence check.
            self._exchange({m: EXIT_MOTOR_MODE for m in self.motors})
        except HalError:
            self._shutdown_buses()
            raise

    def _open_buses(self) -> None:
        import can

        self._counters = {ch: BusCounters(ch) for ch in self.channels}
        self._bus_off = {}
        extra: dict[str, Any] = {}
        if self.interface == "socketcan":
            # Error frames are off in the kernel unless the socket asks: without this a bus-off
            # is invisible. python-can sets CAN_RAW_ERR_FILTER to all classes when asked.
            extra["ignore_rx_error_frames"] = False
        try:
            for ch in self.channels:
                self._buses[ch] = can.Bus(
                    interface=self.interface,
                    channel=self.channel_map.get(ch, ch),
                    bitrate=self.config.bitrate,
                    **extra,
                )
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            self._shutdown_buses()
            raise DriverIOError(
                f"can driver: cannot open interface {self.interface!r} channel {ch!r}: {exc}; "
                "check the adapter is plugged in and the link is up (ip link set can0 up type can "
                "bitrate 1000000)"
            ) from exc

    def _enable(self) -> None:
        try:
            self._exchange({m: ENTER_MOTOR_MODE for m in self._torqued()})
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

    def scan(self, ids: tuple[int, ...] | range, wait: float = 0.05) -> list[ServoInfo]:
        """Ask every id on every channel for its state (exit motor mode: limp) and list who answered.

        Needs the driver closed: it opens the buses alone, without the presence check of
        ``open()``, so missing motors are found rather than fatal. A motor answers with its id
        in byte 0 on the channel's reply id; ``wait`` (s) is how long replies are collected.
        """
        import can

        if self.state is not DriverState.CLOSED:
            raise LifecycleError(f"can driver: scan() needs state closed, it is {self.state.value}")
        self._open_buses()
        found: list[ServoInfo] = []
        model = MOTOR_MODELS[self.config.joints[self.joint_names[0]].model]
        models = {(m.channel, m.can_id): m.model for m in self.motors}
        try:
            for ch, bus in self._buses.items():
                for can_id in ids:
                    bus.send(
                        can.Message(
                            arbitration_id=can_id, data=EXIT_MOTOR_MODE, is_extended_id=False
                        )
                    )
                    self._counters[ch].tx += 1
                deadline = time.perf_counter() + max(wait, self.config.reply_timeout)
                seen: set[int] = set()
                while (left := deadline - time.perf_counter()) > 0:
                    msg = bus.recv(timeout=left)
                    if msg is None:
                        break
                    data = bytes(msg.data)
                    if (
                        msg.is_error_frame
                        or msg.arbitration_id != self.reply_ids[ch]
                        or len(data) != self.config.reply_length
                        or data[0] not in ids
                        or data[0] in seen
                    ):
                        self._counters[ch].stray += 1
                        continue
                    seen.add(data[0])
                    self._counters[ch].rx += 1
                    reply = unpack_reply(data, models.get((ch, data[0]), model))
                    temperature = float(data[6]) if len(data) == 8 else None
                    found.append(
                        ServoInfo(data[0], ch, position=reply.position, temperature=temperature)
                    )
        except can.CanError as exc:
            raise DriverIOError(f"can driver: scan failed: {exc}; check the adapter") from exc
        finally:
            self._shutdown_buses()
        return sorted(found, key=lambda s: (s.bus, s.servo_id))

    def bus_stats(self) -> dict[str, BusStats]:
        """Per channel: tx/rx, reply latency, timeouts, stray frames, error frames, last error."""
        return {ch: c.snapshot() for ch, c in self._counters.items()}

    @property
    def measured_torque(self) -> np.ndarray:
        """Torque (N·m, motor frame) of the last replies, in joint order."""
        return self._torque.copy()

    # --- bus exchange ----------------------------------------------------------------------
    def _torqued(self) -> list[_Motor]:
        return [m for m in self.motors if self.torque_mask[m.index]]

    def _command_frames(self) -> dict[_Motor, bytes]:
        # A motor left limp (enable(joints=...)) is polled with exit-motor-mode, which answers
        # with its state and keeps it limp.
        return {
            m: pack_command(
                MitCommand(float(self._command[m.index]), 0.0, m.kp, m.kd, 0.0), m.model
            )
            if self.torque_mask[m.index]
            else EXIT_MOTOR_MODE
            for m in self.motors
        }

    def _exchange(self, frames: dict[_Motor, bytes]) -> None:
        """Send one frame per motor, then collect one reply from each within the timeout."""
        import can

        for ch, bus in self._buses.items():
            # Whatever arrived since the last tick: late replies, foreign traffic, error frames.
            while (msg := bus.recv(timeout=0.0)) is not None:
                self._take(ch, msg, {}, {})
        self._check_bus_state()
        pending: dict[str, dict[int, _Motor]] = {ch: {} for ch in self.channels}
        sent_at: dict[_Motor, float] = {}
        for motor, data in frames.items():
            msg = can.Message(arbitration_id=motor.can_id, data=data, is_extended_id=False)
            try:
                self._buses[motor.channel].send(msg)
            except can.CanError as exc:
                self._counters[motor.channel].last_error = f"send failed: {exc}"
                raise DriverIOError(
                    f"can driver: sending to {motor.where()} failed: {exc}; "
                    "check wiring, termination and bitrate (ip -details link show "
                    f"{self.channel_map.get(motor.channel, motor.channel)})"
                ) from exc
            sent_at[motor] = time.perf_counter()
            self._counters[motor.channel].tx += 1
            pending[motor.channel][motor.can_id] = motor
        deadline = time.perf_counter() + self.config.reply_timeout
        for ch, waiting in pending.items():
            bus = self._buses[ch]
            while waiting:
                left = deadline - time.perf_counter()
                msg = bus.recv(timeout=max(left, 0.0))
                if msg is None:
                    break
                self._take(ch, msg, waiting, sent_at)
        self._check_bus_state()
        missing = [m for waiting in pending.values() for m in waiting.values()]
        if missing:
            self._fresh = False
            for m in missing:
                self._counters[m.channel].timeouts += 1
            names = ", ".join(repr(m.joint) for m in missing)
            first = missing[0]
            stray = sum(self._counters[m.channel].stray for m in missing[:1])
            text = (
                f"can driver: no reply from {first.where()} on reply id "
                f"0x{self.reply_ids[first.channel]:X} within "
                f"{self.config.reply_timeout * 1e3:.1f} ms (missing: {names}; "
                f"{stray} stray frames on {first.channel} so far); "
                "check power, id and wiring of that motor"
            )
            self._counters[first.channel].last_error = text
            raise DriverTimeoutError(text)
        self._stamp = time.monotonic()
        self._fresh = True

    def _take(
        self, ch: str, msg: Any, waiting: dict[int, _Motor], sent_at: dict[_Motor, float]
    ) -> None:
        counters = self._counters[ch]
        if msg.is_error_frame:
            err = decode_error_frame(msg.arbitration_id, bytes(msg.data))
            counters.error_frames += 1
            counters.bus_off += err.bus_off
            counters.error_passive += err.error_passive
            counters.warnings += err.warning
            counters.last_error = f"error frame: {err.describe()}"
            log.warning("can driver: %s: %s", ch, counters.last_error)
            if err.bus_off:
                self._bus_off[ch] = err.describe()
            return
        data = bytes(msg.data)
        reply_id = self.reply_ids[ch]
        motor = None
        if (
            not msg.is_extended_id
            and not msg.is_remote_frame
            and msg.arbitration_id == reply_id
            and len(data) == self.config.reply_length
        ):
            motor = waiting.pop(data[0], None)
        if motor is None:
            counters.stray += 1
            return
        counters.reply(time.perf_counter() - sent_at[motor])
        reply: MitReply = unpack_reply(data, motor.model)
        self._position[motor.index] = reply.position
        self._velocity[motor.index] = reply.velocity
        self._torque[motor.index] = reply.torque

    def _check_bus_state(self) -> None:
        import can

        for ch, bus in self._buses.items():
            try:
                state = bus.state
            except NotImplementedError:
                continue
            if state is can.BusState.ERROR and ch not in self._bus_off:
                self._counters[ch].bus_off += 1
                self._bus_off[ch] = "python-can reports the bus in ERROR state"
        if self._bus_off:
            ch, why = next(iter(self._bus_off.items()))
            device = self.channel_map.get(ch, ch)
            text = (
                f"can driver: channel {ch!r} ({device}) is bus-off: {why}; the controller stopped "
                "sending. Check termination (60 ohm between CAN_H and CAN_L), wiring and bitrate, "
                f"then restart the link (ip link set {device} type can restart-ms 100)"
            )
            self._counters[ch].last_error = text
            raise DriverIOError(text)

    def _shutdown_buses(self) -> None:
        buses, self._buses = self._buses, {}
        for bus in buses.values():
            bus.shutdown()
