"""The onboard service: a fixed-rate loop from the newest valid command to the servos.

Each tick (``tick(now)``): take the newest command accepted by the zenoh callback, run the mode
machine (watchdog, e-stop and fault latches), the locomotion controller and the HAL, tick the
attached components (e.g. a simulated robot's mocap stream, which the CLI attaches), then publish
State and Heartbeat at their rates. The zenoh callbacks only decode and validate (under a lock);
nothing they receive acts on the robot until the next tick. The clock is injected: ``RealClock``
on the robot, ``LockstepClock`` in tests. Reference: ``docs/onboard.md``.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hal.driver import Driver
from hal.errors import HalError
from hal.robot import RobotDescription
from hal.types import DriverState
from onboard.config import OnboardConfig, driver_kwargs
from onboard.locomotion.controller import LocomotionController
from onboard.modes import ModeDecision, ModeEvent, ModeMachine
from onboard.stand_ramp import StandRamp
from wire.clock import LoopClock
from wire.link import Link
from wire.protocol import (
    Command,
    CommandValidator,
    Echo,
    EStopAction,
    EStopValidator,
    Heartbeat,
    LogState,
    MessageValidator,
    Mode,
    PeerClock,
    ProtocolError,
    Role,
    Sender,
    State,
    StopCause,
    check_age,
    cmd_key,
    estop_key,
    heartbeat_key,
    state_key,
)
from wire.protocol.clock_offset import OffsetEstimate, PeerClocks, Update
from wire.protocol.codec import MAX_CLOCKS
from wire.protocol.errors import NotPermitted
from wire.protocol.validator import SessionOwners
from wire.security import is_loopback, is_operator, may_command
from wire.telemetry import RateLimitedCounts, Recorder

log = logging.getLogger(__name__)

#: How long a peer's clock jump stays listed in State's faults (its count stays in ``clocks``).
CLOCK_FAULT_SHOWN_S = 10.0


def _stop_detail(cmd: Command | None) -> str | None:
    """The sender's stated cause of a STOP command, for the mode reason (None if not given)."""
    if cmd is None or not cmd.stop or cmd.stop_cause is StopCause.UNSPECIFIED:
        return None
    return cmd.stop_cause.text


#: a rejection reason is logged at most once per this many seconds (all are counted)
REJECTION_LOG_INTERVAL_S = 1.0
MAX_FAULTS_REPORTED = 16


def _clip_text(text: str, max_bytes: int) -> str:
    raw = text.encode("utf-8")
    return text if len(raw) <= max_bytes else raw[:max_bytes].decode("utf-8", "ignore")


@dataclass(frozen=True)
class LoopStats:
    """Loop period statistics over the sliding window (s), and the clock's overrun count."""

    p50_s: float
    p99_s: float
    max_s: float
    overruns: int


@dataclass(frozen=True)
class ServiceOutputs:
    """What an attached component may use of the service: its robot id, a publisher on its link,
    its sender (``send(publish, msg)`` seals with the service's session and sequence), its log
    and its wall clock."""

    robot_id: str
    publisher: Callable[[str], Callable[[bytes], None]]
    send: Callable[[Callable[[bytes], None], Any], None]
    record: Callable[[str, dict[str, Any]], None]
    wall_ns: Callable[[], int]


class Attachment(Protocol):
    """A component run beside the loop: started with the service, ticked after each period's
    sensing (on the loop thread, so it needs no lock of its own)."""

    def start(self, out: ServiceOutputs) -> None:
        """Declare keys on the service's link."""

    def tick(self, now: float) -> None:
        """One control period at loop time ``now`` (s)."""


class OnboardService:
    """The onboard loop for one robot: command -> modes -> controller -> driver -> state."""

    def __init__(
        self,
        cfg: OnboardConfig,
        driver: Driver,
        robot: RobotDescription,
        clock: LoopClock,
        link: Link,
        recorder: Recorder | None = None,
        live: Any | None = None,
        attachments: Sequence[Attachment] = (),
        sim_time: Callable[[], float] | None = None,
    ) -> None:
        """``live``: a :class:`onboard.foxglove_live.LiveServer` fed by the recorder's thread.

        ``attachments`` are started with the service and ticked every period after sensing.
        ``sim_time`` gives State's ``sim_time_s`` (a simulated robot's clock; None on hardware).
        """
        self.cfg = cfg
        self.driver = driver
        self.robot = robot
        self.clock = clock
        self.link = link
        self.robot_id = cfg.robot_id or robot.robot_id
        self.controller = LocomotionController(robot)
        self.modes = ModeMachine(cfg.modes)
        self.stand_ramp = StandRamp(cfg.stand.ramp_s, robot.max_speed)
        # Peer clock estimates from the heartbeat exchange; guarded by _lock like the validators.
        self.clocks = PeerClocks(cfg.clock)
        self.command_validator = CommandValidator(
            cfg.validator, self.controller.limits, clock=self.clocks.estimate
        )
        self.estop_validator = EStopValidator(cfg.validator, clock=self.clocks.estimate)
        # A heartbeat is aged only after it has fed the clock exchange (see _on_heartbeat).
        self.heartbeat_validator: MessageValidator[Heartbeat] = MessageValidator(
            Heartbeat, cfg.validator, check_age=False
        )
        self.sender = Sender()
        #: the authenticated identity of this robot's session (None: a plaintext link)
        self.identity: str | None = getattr(link, "identity", None)
        # On a secure link a session id belongs to the identity first heard with it.
        self.session_owners = SessionOwners(cfg.validator.max_sessions)
        #: listed in State's faults (not latched) while the link is plaintext off loopback
        self.insecure_notice: str | None = None
        endpoints = [*getattr(link, "listen", []), *getattr(link, "connect", [])]
        exposed = [ep for ep in endpoints if not is_loopback(ep)]
        if self.identity is None and exposed:
            self.insecure_notice = (
                f"insecure link: plaintext and unauthenticated on {', '.join(exposed)} "
                "(--insecure); anyone who reaches it may command the robot, use --secure DIR"
            )
            log.warning("onboard: %s", self.insecure_notice)
        if recorder is None and (cfg.telemetry.log_dir is not None or live is not None):
            from onboard.foxglove_view import make_view

            stamp = time.strftime("%Y%m%d-%H%M%S")
            log_dir = cfg.telemetry.log_dir
            recorder = Recorder(
                None
                if log_dir is None
                else Path(log_dir) / f"onboard-{self.robot_id}-{stamp}.mcap",
                queue_size=cfg.telemetry.queue_size,
                flush_s=cfg.telemetry.flush_s,
                view=make_view(robot, required=live is not None),
                live=live,
            )
        self.recorder = recorder
        self.attachments = tuple(attachments)
        self._sim_time = sim_time

        rate = cfg.loop.rate_hz
        self._state_every = max(1, round(rate / cfg.loop.state_rate_hz))
        self._heartbeat_every = max(1, round(rate / cfg.loop.heartbeat_rate_hz))

        # Written by zenoh callback threads, read by tick(): guarded by _lock.
        self._lock = threading.Lock()
        self._command: Command | None = None
        self._command_t: float | None = None  # loop time of acceptance
        self._estop_requested = False
        self._reset_requested = False
        self._arm_requested = False
        # Last heartbeat (loop time) per offboard session; the lease holder's one decides link_lost.
        self._heartbeat_t: dict[int, float] = {}
        self._last_logged: dict[str, float] = {}
        self._rejection_records = RateLimitedCounts(REJECTION_LOG_INTERVAL_S)
        #: rejected messages by key ("cmd", "estop", "heartbeat") and reason
        self.rejections_by_key: dict[str, dict[str, int]] = {}

        self.faults: list[str] = []
        self._clock_fault: tuple[str, float] | None = None  # (text, monotonic time) of a jump
        self.ticks = 0
        self.decision: ModeDecision | None = None
        self._periods: deque[float] = deque(maxlen=cfg.loop.stats_window)
        self._last_tick_t: float | None = None
        self._applied = np.zeros(len(robot.joint_names))
        self._measured = np.zeros(len(robot.joint_names))
        self._holding = False
        self._publish_state: Any = None
        self._publish_heartbeat: Any = None
        self._started = False
        self._stopping = False
        self._closed = False

    # --- lifecycle -----------------------------------------------------------------------------
    def start(self) -> None:
        """Open and enable the driver, declare the zenoh keys, start the clock.

        Raises the driver's HalError if it cannot start (a fault at start-up).
        """
        if self._started:
            return
        if self.driver.state is DriverState.CLOSED:
            self.driver.open()
        if self.driver.state is DriverState.OPEN:
            self.driver.enable()
        js = self.driver.read_state()
        self._measured = np.asarray(js.position, float).copy()
        self._applied = self._measured.copy()  # hold where the joints are, even outside limits
        self.controller.reset(self._measured)
        self.stand_ramp.restart(self._measured)
        rid = self.robot_id
        self._publish_state = self.link.publisher(state_key(rid))
        self._publish_heartbeat = self.link.publisher(heartbeat_key(rid, "onboard"), urgent=True)
        outputs = ServiceOutputs(
            rid, self.link.publisher, self._send, self._record, self.clock.wall_ns
        )
        for attachment in self.attachments:
            attachment.start(outputs)
        self.link.subscribe_from(cmd_key(rid), self._on_command)
        self.link.subscribe_from(estop_key(rid), self._on_estop)
        self.link.subscribe_from(heartbeat_key(rid, "offboard"), self._on_heartbeat)
        self.clock.start()
        self._record(
            "/mode", {"t": 0.0, "previous": None, "mode": "STAND", "reason": self.modes.reason}
        )
        self._started = True

    def run(self, until: float | None = None) -> None:
        """Tick at the clock's rate until ``stop()`` (or loop time ``until``), then ``close()``."""
        try:
            self.start()
            while not self._stopping:
                now = self.clock.tick()
                if until is not None and now >= until:
                    break
                self.tick(now)
        finally:
            self.close()

    def stop(self) -> None:
        """Ask ``run()`` to finish after the current tick (safe from a signal handler)."""
        self._stopping = True

    def close(self) -> None:
        """Shut down: torque off, close the driver, the zenoh session and the log (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.driver.state is DriverState.ENABLED:
                try:
                    self.driver.disable()
                except HalError as exc:
                    log.warning("onboard: torque off at shutdown failed: %s", exc)
            self.driver.close()
        finally:
            try:
                self.link.close()
            finally:
                if self.recorder is not None:
                    with self._lock:
                        pending = self._rejection_records.pending()
                    for (key, reason), n in pending.items():  # type: ignore[misc]
                        self._record("/rejection", {"key": key, "reason": reason, "count": n})
                    self.recorder.close()

    def __enter__(self) -> OnboardService:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- zenoh callbacks (other threads) -------------------------------------------------------
    def _reject(self, key: str, exc: ProtocolError) -> None:
        # Caller holds _lock.
        by_reason = self.rejections_by_key.setdefault(key, {})
        by_reason[exc.reason] = by_reason.get(exc.reason, 0) + 1
        mono = time.monotonic()
        n = self._rejection_records.add((key, exc.reason), mono)
        if n is not None:
            # One record per reason and interval, with the count since the previous one.
            self._record(
                "/rejection",
                {
                    "key": key,
                    "reason": exc.reason,
                    "count": n,
                    "interval_s": REJECTION_LOG_INTERVAL_S,
                    "problem": exc.problem,
                },
            )
        tag = f"{key}/{exc.reason}"
        if mono - self._last_logged.get(tag, -1e9) >= REJECTION_LOG_INTERVAL_S:
            self._last_logged[tag] = mono
            log.warning(
                "onboard: rejected %s message (%d so far for %s): %s",
                key,
                by_reason[exc.reason],
                exc.reason,
                exc.problem,
            )

    def _receive(
        self,
        key: str,
        payload: bytes,
        sender: str | None,
        take: Callable[[bytes, int, str | None], dict[str, Any] | None],
    ) -> None:
        """Every zenoh callback's step: ``take(payload, now_ns, sender)`` validates and applies the
        message under the lock; a ProtocolError it raises is counted, logged and recorded as a
        rejection of ``key``; the record it returns goes to the log as ``/<key>``."""
        now_ns = self.clock.wall_ns()
        with self._lock:
            try:
                record = take(payload, now_ns, sender)
            except ProtocolError as exc:
                self._reject(key, exc)
                return
        if record is not None:
            self._record(f"/{key}", record)

    def _on_command(self, _key: str, payload: bytes, sender: str | None = None) -> None:
        self._receive("cmd", payload, sender, self._take_command)

    def _on_estop(self, _key: str, payload: bytes, sender: str | None = None) -> None:
        self._receive("estop", payload, sender, self._take_estop)

    def _on_heartbeat(self, _key: str, payload: bytes, sender: str | None = None) -> None:
        self._receive("heartbeat", payload, sender, self._take_heartbeat)

    def _take_command(self, payload: bytes, now_ns: int, sender: str | None) -> dict[str, Any]:
        # Caller holds _lock.
        if sender is not None and not may_command(sender, self.robot_id):
            raise NotPermitted(f"{sender} may not command robot {self.robot_id}")
        cmd = self.command_validator.accept(payload, now_ns, sender)
        self._command = cmd
        self._command_t = self.clock.now()
        h = cmd.header
        return {
            "session": f"{h.session:016x}",
            "seq": h.seq,
            "stamp_ns": h.stamp_ns,
            "left_m": cmd.left_m,
            "right_m": cmd.right_m,
            "spine_rad": cmd.spine_rad,
            "stop": cmd.stop,
        }

    def _take_estop(self, payload: bytes, now_ns: int, sender: str | None) -> dict[str, Any]:
        # Caller holds _lock.
        operator = sender is None or is_operator(sender)
        msg = self.estop_validator.accept(payload, now_ns, sender, may_release=operator)
        if msg.action is EStopAction.ESTOP:
            self._estop_requested = True
        elif msg.action is EStopAction.RESET:
            self._reset_requested = True
        else:
            self._arm_requested = True
        record: dict[str, Any] = {"action": msg.action.name, "seq": msg.header.seq}
        override = self.estop_validator.last_override
        if override is not None:
            self._log_override(override)
            record["override"] = override.reason
            record["problem"] = override.problem
        return record

    def _log_override(self, exc: ProtocolError) -> None:
        # Caller holds _lock. Applied anyway: stopping never waits for a clock or a sequence.
        n = self.estop_validator.overridden[exc.reason]
        mono = time.monotonic()
        tag = f"estop-override/{exc.reason}"
        if mono - self._last_logged.get(tag, -1e9) >= REJECTION_LOG_INTERVAL_S:
            self._last_logged[tag] = mono
            log.warning(
                "onboard: e-stop applied although it failed the %s check (%d so far): %s",
                exc.reason,
                n,
                exc.problem,
            )

    def _take_heartbeat(self, payload: bytes, now_ns: int, sender: str | None) -> None:
        # Caller holds _lock.
        hb = self.heartbeat_validator.accept(payload, now_ns, sender)
        if sender is not None:
            # Clock estimates are per session: only its owner may feed one.
            self.session_owners.claim(hb.header.session, sender)
        self._clock_exchange(hb, now_ns)
        # Aged only after feeding the exchange, so a jumped clock is still measured.
        self._age_heartbeat(hb, now_ns)
        beats = self._heartbeat_t
        beats.pop(hb.header.session, None)
        beats[hb.header.session] = self.clock.now()
        while len(beats) > self.cfg.validator.max_sessions:
            beats.pop(next(iter(beats)))

    def _clock_exchange(self, hb: Heartbeat, now_ns: int) -> None:
        # Caller holds _lock. Echo this peer next time; close the exchange it echoes of ours.
        session = hb.header.session
        self.clocks.heard(session, hb.header.stamp_ns, now_ns)
        for echo in hb.echoes:
            if echo.session == self.sender.session:
                update = self.clocks.exchange(
                    session, echo.t1_ns, echo.t2_ns, hb.header.stamp_ns, now_ns
                )
                if update.jump_ns is not None:
                    self._clock_jump(session, update)
                break

    def _age_heartbeat(self, hb: Heartbeat, now_ns: int) -> None:
        est = self.clocks.estimate(hb.header.session)
        if est is not None:  # before the first exchange the stamp says nothing about age
            v = self.cfg.validator
            check_age(hb.header, now_ns, v.max_age_s, v.max_future_s, est)

    def _clock_jump(self, session: int, update: Update) -> None:
        est = update.estimate
        what = "re-synced to" if update.resynced else "kept"
        text = (
            f"clock of session {session:016x} jumped by {update.jump_ns / 1e9:+.6f} s "  # type: ignore[operator]
            f"(beyond max_jump_s {self.cfg.clock.max_jump_s} s); estimate {what} "
            f"{0.0 if est is None else est.offset_ns / 1e9:+.6f} s"
        )
        log.error("onboard: %s", text)
        self._clock_fault = (text, time.monotonic())
        self._record(
            "/clock",
            {
                "session": f"{session:016x}",
                "jump_s": update.jump_ns / 1e9,  # type: ignore[operator]
                "resynced": update.resynced,
                "offset_s": None if est is None else est.offset_ns / 1e9,
                "text": text,
            },
        )

    def _echoes(self) -> tuple[Echo, ...]:
        with self._lock:
            return self.clocks.echoes()

    # --- the loop body -------------------------------------------------------------------------
    def tick(self, now: float) -> ModeDecision:
        """One control period at loop time ``now`` (s): modes, controller, driver, publish."""
        self._last_period = None
        if self._last_tick_t is not None:
            self._last_period = now - self._last_tick_t
            self._periods.append(self._last_period)
        self._last_tick_t = now
        with self._lock:
            cmd, cmd_t = self._command, self._command_t
            estop, reset, arm = self._estop_requested, self._reset_requested, self._arm_requested
            self._estop_requested = self._reset_requested = self._arm_requested = False
            holder = None if cmd is None else cmd.header.session
            heartbeat_t = self._heartbeat_t.get(holder) if holder is not None else None
        if reset and self.modes.mode is Mode.FAULT:
            self._recover()
        fault = self.faults[-1] if self.faults else None
        link_lost = heartbeat_t is not None and now - heartbeat_t > self.cfg.loop.link_timeout_s
        decision = self.modes.update(
            now,
            # No gait command is taken before the soft start reached the stand pose.
            self.modes.is_fresh(now, cmd_t) and self.stand_ramp.done(),
            None if cmd is None else cmd.to_locomotion(),
            estop,
            reset,
            fault,
            link_lost=link_lost,
            arm=arm,
            stop_detail=_stop_detail(cmd),
        )
        self.decision = decision
        if decision.event is not None:
            self._on_mode_event(decision.event)
        self._actuate(now, decision)
        self._sense()
        for attachment in self.attachments:
            attachment.tick(now)
        # A mode change goes out at once: an e-stop is confirmed within the tick that applies it.
        if self.ticks % self._state_every == 0 or decision.event is not None:
            self._send_state(now, decision, cmd, cmd_t)
        if self.ticks % self._heartbeat_every == 0:
            self._send(
                self._publish_heartbeat, Heartbeat(Role.ONBOARD, max(now, 0.0), self._echoes())
            )
        self.ticks += 1
        return decision

    def _actuate(self, now: float, decision: ModeDecision) -> None:
        driver = self.driver
        if decision.mode is Mode.FAULT or driver.state is DriverState.FAULTED:
            self._torque_off()
            return
        if not decision.torque_on:  # e-stop with estop_torque_off
            self._torque_off()
            self._holding = True
            return
        try:
            if driver.state is DriverState.OPEN:  # torque back on after an e-stop reset
                driver.enable()
                resting = driver.read_state().position
                self._applied = np.asarray(resting, float).copy()
                self.stand_ramp.restart(resting)
            if decision.hold_position:
                targets = self._applied
                self._holding = True
            else:
                if self._holding:
                    # Leaving a hold: restart the gait blend from where the joints are.
                    self.controller.reset(self._measured)
                    self._holding = False
                    if not self.stand_ramp.done():
                        self.stand_ramp.restart(self._measured)
                targets = self.controller.step(now, decision.command_to_apply)
                if not self.stand_ramp.done():
                    targets = self.stand_ramp.blend(now, targets)
            # The measured period lets a late tick move as far as the servos could meanwhile.
            self._applied = driver.write_targets(targets, dt=self._last_period)
        except HalError as exc:
            self._add_fault(str(exc))

    def _torque_off(self) -> None:
        if self.driver.state is DriverState.ENABLED:
            try:
                self.driver.disable()
            except HalError as exc:
                self._add_fault(f"torque off failed: {exc}")

    def _sense(self) -> None:
        driver = self.driver
        try:
            js = driver.read_state()
        except HalError as exc:
            self._add_fault(str(exc))
            return
        self._measured = np.asarray(js.position, float)
        for text in js.faults:
            self._add_fault(text)
        if driver.state is DriverState.FAULTED and not self.faults:
            self._add_fault("; ".join(driver.faults) or f"{driver.name} driver faulted")

    def _add_fault(self, text: str) -> None:
        if text not in self.faults:
            log.error("onboard: driver fault: %s", text)
            self.faults.append(text)
            self._record("/fault", {"fault": text})

    def _recover(self) -> None:
        """A RESET in FAULT: reopen the driver; the fault clears only if that works."""
        driver = self.driver
        try:
            driver.close()
            driver.open()
            driver.enable()
            js = driver.read_state()
        except HalError as exc:
            log.error("onboard: reset refused, the driver still faults: %s", exc)
            self._add_fault(str(exc))
            return
        if js.faults:
            return
        self.faults.clear()
        self._measured = np.asarray(js.position, float)
        self._applied = self._measured.copy()  # hold where the joints are, even outside limits
        self.controller.reset(self._measured)
        self.stand_ramp.restart(self._measured)
        self._holding = False

    def _on_mode_event(self, event: ModeEvent) -> None:
        log.info("onboard: %s -> %s (%s)", event.previous.name, event.mode.name, event.reason)
        self._record(
            "/mode",
            {
                "t": event.t,
                "previous": event.previous.name,
                "mode": event.mode.name,
                "reason": event.reason,
            },
        )

    # --- outputs -------------------------------------------------------------------------------
    def _send(self, publish: Any, msg: Any) -> None:
        try:
            data = self.sender.seal(msg, self.clock.wall_ns())
        except ProtocolError as exc:
            log.error("onboard: could not encode %s: %s", type(msg).__name__, exc)
            return
        publish(data)

    def loop_stats(self) -> LoopStats:
        """Period p50/p99/max over the window (0 before two ticks) and overruns."""
        overruns = int(getattr(self.clock, "overruns", 0))
        if not self._periods:
            return LoopStats(0.0, 0.0, 0.0, overruns)
        arr = np.fromiter(self._periods, float, len(self._periods))
        p50, p99 = np.percentile(arr, (50.0, 99.0))
        return LoopStats(float(p50), float(p99), float(arr.max()), overruns)

    def rejections(self) -> dict[str, int]:
        """Rejected messages by reason code, over all keys."""
        out: dict[str, int] = {}
        with self._lock:
            for by_reason in self.rejections_by_key.values():
                for reason, n in by_reason.items():
                    out[reason] = out.get(reason, 0) + n
        return out

    def state(self, now: float | None = None) -> State:
        """The State message for loop time ``now`` (default: the last tick's)."""
        if now is None:
            now = self._last_tick_t if self._last_tick_t is not None else 0.0
        decision = self.decision
        mode = decision.mode if decision is not None else self.modes.mode
        reason = decision.reason if decision is not None else self.modes.reason
        with self._lock:
            cmd, cmd_t = self._command, self._command_t
        return self._build_state(now, mode, reason, cmd, cmd_t)

    def peer_clocks(self) -> tuple[PeerClock, ...]:
        """Clock estimates of the peers (State's ``clocks``): the most recently updated last."""
        with self._lock:
            estimates = self.clocks.estimates()
        return tuple(_peer_clock(s, e) for s, e in list(estimates.items())[-MAX_CLOCKS:])

    def _build_state(
        self, now: float, mode: Mode, reason: str, cmd: Command | None, cmd_t: float | None
    ) -> State:
        stats = self.loop_stats()
        sim_time = None if self._sim_time is None else self._sim_time()
        faults = [_clip_text(f, 255) for f in self.faults[-MAX_FAULTS_REPORTED:]]
        if self.insecure_notice is not None:
            faults = [*faults[-(MAX_FAULTS_REPORTED - 1) :], _clip_text(self.insecure_notice, 255)]
        log_state, log_counts = LogState.OFF, (0, 0, 0)
        if self.recorder is not None and self.recorder.path is not None:  # None: live view only
            st = self.recorder.status()
            log_state, log_counts = st.state, (st.records, st.dropped, st.faults)
            if st.error is not None:
                # Reported, not latched: the mode machine only sees the driver's faults.
                faults = [*faults[-(MAX_FAULTS_REPORTED - 1) :], _clip_text(st.error, 255)]
        jump = self._clock_fault
        if jump is not None and time.monotonic() - jump[1] <= CLOCK_FAULT_SHOWN_S:
            # Reported like the recorder's fault: in State, not latched (the jumps count stays).
            faults = [*faults[-(MAX_FAULTS_REPORTED - 1) :], _clip_text(jump[0], 255)]
        return State(
            mode=Mode(mode),
            mode_reason=_clip_text(reason, 255),
            last_cmd_seq=None if cmd is None else cmd.header.seq,
            last_cmd_age_s=None if cmd_t is None else max(now - cmd_t, 0.0),
            measured=tuple(float(v) for v in self._measured),
            applied=tuple(float(v) for v in self._applied),
            clamp_count=int(self.driver.counters.total),
            rejections=self.rejections(),
            period_p50_s=stats.p50_s,
            period_p99_s=stats.p99_s,
            period_max_s=stats.max_s,
            overruns=stats.overruns,
            faults=tuple(faults),
            driver=self.driver.name,
            sim_time_s=None if sim_time is None else max(float(sim_time), 0.0),
            armed=self.modes.armed,
            log_state=log_state,
            log_records=log_counts[0],
            log_dropped=log_counts[1],
            log_faults=log_counts[2],
            clocks=self.peer_clocks(),
        )

    def _send_state(
        self, now: float, decision: ModeDecision, cmd: Command | None, cmd_t: float | None
    ) -> None:
        state = self._build_state(now, decision.mode, decision.reason, cmd, cmd_t)
        self._send(self._publish_state, state)
        if self.recorder is not None:
            self._record("/state", state_dict(state, now))
            buses = self.driver.bus_stats()
            if buses:
                self._record("/bus", {name: dataclasses.asdict(b) for name, b in buses.items()})

    def _record(self, channel: str, message: dict[str, Any]) -> None:
        if self.recorder is not None:
            self.recorder.write(channel, message)


def state_dict(state: State, t: float | None = None) -> dict[str, Any]:
    """A State as a JSON-ready dict (what ``salamander monitor --json`` prints, plus ``t``)."""
    h = state.header
    return {
        "t": t,
        "mode": state.mode.name,
        "mode_reason": state.mode_reason,
        "cmd_seq": state.last_cmd_seq,
        "cmd_age_s": state.last_cmd_age_s,
        "measured": list(state.measured),
        "applied": list(state.applied),
        "clamp_count": state.clamp_count,
        "rejections": dict(state.rejections),
        "period_p50_s": state.period_p50_s,
        "period_p99_s": state.period_p99_s,
        "period_max_s": state.period_max_s,
        "overruns": state.overruns,
        "faults": list(state.faults),
        "driver": state.driver,
        "sim_time_s": state.sim_time_s,
        "armed": state.armed,
        "log_state": state.log_state.name,
        "log_records": state.log_records,
        "log_dropped": state.log_dropped,
        "log_faults": state.log_faults,
        "clocks": [
            {
                "session": f"{c.session:016x}",
                "offset_s": c.offset_s,
                "uncertainty_s": c.uncertainty_s,
                "rtt_s": c.rtt_s,
                "jumps": c.jumps,
            }
            for c in state.clocks
        ],
        "seq": h.seq,
        "stamp_ns": h.stamp_ns,
    }


def _peer_clock(session: int, est: OffsetEstimate) -> PeerClock:
    return PeerClock(
        session, est.offset_ns / 1e9, est.uncertainty_ns / 1e9, est.rtt_ns / 1e9, est.jumps
    )


def build_driver(
    cfg: OnboardConfig, robot: RobotDescription, clock_mode: str | None = None
) -> tuple[Driver, LoopClock]:
    """The configured driver (created, not opened) and the clock that goes with it.

    ``clock_mode`` ("realtime" or "lockstep", default realtime) sets the mujoco driver's mode;
    the bus drivers only run in real time. Raises ConfigError for a bad combination.
    """
    from hal.registry import create_driver
    from typedconfig import ConfigError
    from wire.clock import LockstepClock, RealClock

    kwargs = driver_kwargs(cfg, robot)
    name = cfg.driver.name
    if name == "mujoco":
        mode = clock_mode or kwargs.get("mode", "realtime")
        kwargs["mode"] = mode
    else:
        mode = clock_mode or "realtime"
        if mode != "realtime":
            raise ConfigError(
                "--lockstep",
                "",
                f"the {name} driver runs in real time only; lockstep is for mujoco",
            )
    try:
        driver = create_driver(name, robot=robot, period=cfg.period, **kwargs)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, HalError):
            raise
        raise ConfigError("driver.kwargs", "", f"the {name} driver refused them: {exc}") from exc
    clock: LoopClock = LockstepClock(cfg.period) if mode == "lockstep" else RealClock(cfg.period)
    return driver, clock
