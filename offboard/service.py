"""The offboard service: mocap -> fusion -> path tracker -> controller -> Command over zenoh.

One loop at absolute deadlines (``wire.clock.RealClock``), ``commands_per_period`` ticks per
control period: every tick fuses the newest mocap sample, asks the supervisor, and publishes a
Command (the controller's decision, or STOP) and the offboard Heartbeat; every control period the
tracker and the controller run. The onboard's State and Heartbeat arrive on zenoh threads and are
validated there. Rules and the message flow: ``docs/demo.md``; stop rules: ``docs/safety.md``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from offboard.arming import CAUSE as ARM_CAUSE
from offboard.arming import ArmGate
from offboard.controllers.base import ControlInput, Controller
from offboard.fusion import PoseFusion
from offboard.geometry import Pose2D
from offboard.metrics import TrackingMetrics, tracking_metrics
from offboard.mocap.base import MocapSample, MocapSource
from offboard.paths import Path2D
from offboard.service_config import ServiceConfig
from offboard.supervisor import Supervisor, Verdict
from offboard.tracker import PathTracker, TrackingStep
from wire.clock import RealClock
from wire.link import Link
from wire.protocol import (
    Command,
    Echo,
    EStop,
    EStopAction,
    Heartbeat,
    MessageValidator,
    Mode,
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
    stop_flags,
)
from wire.protocol.clock_offset import OffsetEstimate, PeerClocks, Update
from wire.telemetry import RateLimitedCounts

log = logging.getLogger(__name__)

#: The STOP command the planner sends for each stop cause; the robot's State then names the cause.
STOP_CAUSES = {
    "complete": StopCause.PATH_COMPLETE,
    "corridor": StopCause.CORRIDOR,
    "pose": StopCause.MOCAP_STALE,
    "frozen": StopCause.MOCAP_FROZEN,
    "heartbeat": StopCause.HEARTBEAT_LOST,
    ARM_CAUSE: StopCause.WAITING_FOR_ARM,
    "onboard": StopCause.ONBOARD_LATCHED,
}


def stop_message(cause: str | None) -> Command:
    """The STOP command for supervisor cause ``cause`` (None or ``ok``: the planner is stopping)."""
    code = STOP_CAUSES.get(cause or "", StopCause.PLANNER_STOPPING)
    return Command(0.0, 0.0, 0.0, stop_flags(code))


# Onboard modes in which walking commands make no sense: the offboard holds STOP until they clear,
# so the robot does not walk off the instant an e-stop is reset (docs/safety.md).
BLOCKING_MODES = (Mode.ESTOP, Mode.FAULT)
ARM_RESEND_S = 0.05


@dataclass
class OffboardResult:
    """How the run ended: metrics, the trunk positions they came from, onboard counters."""

    metrics: TrackingMetrics
    xy: np.ndarray
    onboard: dict[str, Any]
    counters: dict[str, Any]
    wall_s: float

    def summary(self) -> dict[str, Any]:
        """The JSON object `salamander offboard --json` prints (eval's keys plus onboard counters)."""
        out = self.metrics.as_dict()
        out["wall_s"] = self.wall_s
        out["clamped"] = self.onboard.get("clamp_count")
        out["rejections"] = self.onboard.get("rejections", {})
        out["onboard"] = self.onboard
        out.update(self.counters)
        return out


@dataclass
class _Inbox:
    """What the zenoh callbacks hand to the loop (guarded by ``lock``)."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    state: State | None = None
    state_rx: float | None = None
    heartbeat_rx: float | None = None
    onboard_session: int | None = None
    states: int = 0
    heartbeats: int = 0
    arms: int = 0  # operator ARM requests seen on the e-stop key


class OffboardService:
    """Runs ``controller`` along ``path`` against the onboard reachable through ``link``."""

    def __init__(
        self,
        cfg: ServiceConfig,
        link: Link,
        path: Path2D,
        controller: Controller,
        clock: Any | None = None,
        *,
        robot_id: str = "salamander",
        source: MocapSource | None = None,
        recorder: Any | None = None,
        seconds_max: float | None = None,
        monotonic: Callable[[], float] = time.monotonic,
        arm: bool = False,
    ) -> None:
        self.cfg = cfg
        self.link = link
        self.path = path
        self.controller = controller
        off = cfg.offboard
        self.period = cfg.planner.loop.control_period_s
        self.tick_period = self.period / off.commands_per_period
        self.clock = clock if clock is not None else RealClock(self.tick_period)
        self.robot_id = robot_id
        self.recorder = recorder
        self.seconds_max = cfg.planner.loop.seconds_max if seconds_max is None else seconds_max
        self._mono = monotonic
        self.tracker = PathTracker.for_controller(path, cfg.planner.highlevel, controller)
        self.fusion = PoseFusion(off.fusion)
        self.supervisor = Supervisor(off.supervisor)
        self.sender = Sender()
        self.source = source if source is not None else self._default_source()
        self._publish_cmd = link.publisher(cmd_key(robot_id), urgent=True)
        self._publish_hb = link.publisher(heartbeat_key(robot_id, "offboard"), urgent=True)
        # The planner watches the e-stop key for operators' ARM requests. Their age is the
        # onboard's to judge (it holds the operator's clock estimate); here only order counts.
        self._estop_validator = MessageValidator(EStop, off.heartbeat_validator, check_age=False)
        self.arm_at_start = arm
        self.arm_gate = ArmGate(off.recovery)
        self._arms_handled = 0
        self._inbox = _Inbox()
        self._rejection_records = RateLimitedCounts(1.0)  # guarded by the inbox lock
        self._hb_age_rejections: dict[str, int] = {}
        # The onboard's clock from the heartbeat exchange; guarded by the inbox lock.
        self.clocks = PeerClocks(off.clock)
        self._state_validator = MessageValidator(State, off.state_validator, clock=self._clock_of)
        # A heartbeat is aged only after it has fed the clock exchange (see _on_heartbeat).
        self._hb_validator = MessageValidator(Heartbeat, off.heartbeat_validator, check_age=False)
        self._stop_requested = threading.Event()
        self._started = self._mono()
        # Run state.
        self._cmd: Command | None = None  # the current walking decision (None: decide next tick)
        self._step: TrackingStep | None = None
        self._cross_track: float | None = None
        self._ct_sum2 = 0.0  # cross-track squared, summed over the walking control periods
        self._ct_n = 0
        self._ticks = 0
        self._xy: list[tuple[float, float]] = []
        self._recording = False
        self._walk_started: float | None = None
        self._walk_ended: float | None = None
        self._completed = False
        self._sent_walk = 0
        self._sent_stop = 0
        self._stops_by_cause: dict[str, int] = {}
        self._last_mode: Mode | None = None
        self.last_verdict: Verdict | None = None

    # set-up --------------------------------------------------------------------------------
    def _default_source(self) -> MocapSource:
        from offboard.mocap.base import make_source_from_mapping
        from offboard.mocap.zenoh_stream import SimSource, SimSourceConfig

        mocap = dict(self.cfg.offboard.mocap)
        if mocap.get("source") == "sim":
            from typedconfig import load_section

            raw = dict(mocap.get("sim") or {})
            raw.setdefault("robot_id", self.robot_id)
            sim_cfg = load_section(
                raw, SimSourceConfig, self.cfg.source, "offboard.mocap.zenoh_stream"
            )
            return SimSource(sim_cfg, self.link, self._mono)
        return make_source_from_mapping(mocap, self.cfg.source)

    def _subscribe(self) -> None:
        self.link.subscribe(state_key(self.robot_id), self._on_state)
        self.link.subscribe(heartbeat_key(self.robot_id, "onboard"), self._on_heartbeat)
        self.link.subscribe(estop_key(self.robot_id), self._on_estop)
        self.source.add_listener(self._on_sample)

    def _clock_of(self, session: int) -> OffsetEstimate | None:
        with self._inbox.lock:
            return self.clocks.estimate(session)

    def onboard_clock(self) -> OffsetEstimate | None:
        """The estimate of the onboard's clock (onboard minus this host), None before one exists."""
        with self._inbox.lock:
            session = self._inbox.onboard_session
            return None if session is None else self.clocks.estimate(session)

    def _on_state(self, _key: str, payload: bytes) -> None:
        rx = self._mono()
        try:
            msg = self._state_validator.accept(payload, time.time_ns())
        except ProtocolError as exc:
            self._reject("state", exc)
            return
        with self._inbox.lock:
            self._inbox.state, self._inbox.state_rx = msg, rx
            self._inbox.states += 1
        if self.recorder is not None:
            self.recorder.write("/state", _state_record(msg, self.onboard_clock()))
            if msg.mode != self._last_mode:
                self.recorder.write(
                    "/mode",
                    {
                        "previous": None if self._last_mode is None else self._last_mode.name,
                        "mode": msg.mode.name,
                        "reason": msg.mode_reason,
                    },
                )
        self._last_mode = msg.mode

    def _on_heartbeat(self, _key: str, payload: bytes) -> None:
        rx = self._mono()
        now_ns = time.time_ns()
        try:
            hb = self._hb_validator.accept(payload, now_ns)
        except ProtocolError as exc:
            self._reject("heartbeat", exc)
            return
        session, t3 = hb.header.session, hb.header.stamp_ns
        update = None
        with self._inbox.lock:
            self._inbox.onboard_session = session
            self.clocks.heard(session, t3, now_ns)
            for echo in hb.echoes:
                if echo.session == self.sender.session:
                    update = self.clocks.exchange(session, echo.t1_ns, echo.t2_ns, t3, now_ns)
                    break
            est = self.clocks.estimate(session)
        if update is not None and update.jump_ns is not None:
            self._clock_jump(session, update)
        if est is not None:  # aged after feeding the exchange, so a jumped clock is still seen
            v = self.cfg.offboard.heartbeat_validator
            try:
                check_age(hb.header, now_ns, v.max_age_s, v.max_future_s, est)
            except ProtocolError as exc:
                with self._inbox.lock:
                    self._hb_age_rejections[exc.reason] = (
                        self._hb_age_rejections.get(exc.reason, 0) + 1
                    )
                self._reject("heartbeat", exc)
                return
        with self._inbox.lock:
            self._inbox.heartbeat_rx = rx
            self._inbox.heartbeats += 1

    def _on_estop(self, _key: str, payload: bytes) -> None:
        try:
            msg = self._estop_validator.accept(payload, time.time_ns())
        except ProtocolError as exc:
            log.debug("e-stop request refused: %s", exc)
            return
        if msg.action is EStopAction.ARM:
            with self._inbox.lock:
                self._inbox.arms += 1

    def _reject(self, key: str, exc: ProtocolError) -> None:
        log.debug("%s refused: %s", key, exc)
        with self._inbox.lock:
            n = self._rejection_records.add((key, exc.reason), self._mono())
        if n is not None and self.recorder is not None:
            # One record per key, reason and second, with the count since the previous one.
            self.recorder.write(
                "/rejection",
                {"key": key, "reason": exc.reason, "count": n, "problem": exc.problem},
            )

    def _flush_rejections(self) -> None:
        with self._inbox.lock:
            pending = self._rejection_records.pending()
        if self.recorder is not None:
            for (key, reason), n in pending.items():  # type: ignore[misc]
                self.recorder.write("/rejection", {"key": key, "reason": reason, "count": n})

    def _clock_jump(self, session: int, update: Update) -> None:
        est = update.estimate
        text = (
            f"onboard clock (session {session:016x}) jumped by {update.jump_ns / 1e9:+.6f} s "  # type: ignore[operator]
            f"(beyond max_jump_s {self.cfg.offboard.clock.max_jump_s} s); estimate "
            f"{'re-synced to' if update.resynced else 'kept'} "
            f"{0.0 if est is None else est.offset_ns / 1e9:+.6f} s"
        )
        log.error("offboard: %s", text)
        if self.recorder is not None:
            self.recorder.write(
                "/clock", {"session": f"{session:016x}", "resynced": update.resynced, "text": text}
            )

    def _on_sample(self, sample: MocapSample) -> None:
        if not sample.tracked:
            return
        x, y = float(sample.position[0]), float(sample.position[1])
        if self._recording:
            self._xy.append((x, y))
        if self.recorder is not None:
            self.recorder.write(
                "/mocap",
                {
                    "body": sample.body,
                    "t_capture": sample.t_capture,
                    "x": x,
                    "y": y,
                    "z": float(sample.position[2]),
                    "quaternion": sample.quaternion,
                },
            )

    def request_stop(self) -> None:
        """Ask the loop to stop the robot and end (safe from a signal handler or another thread)."""
        self._stop_requested.set()
        interrupt = getattr(self.clock, "interrupt", None)
        if interrupt is not None:
            interrupt()

    # the loop ------------------------------------------------------------------------------
    def wait_ready(self, timeout: float) -> str | None:
        """Wait for the onboard heartbeat and a first pose; None when ready, else what is missing."""
        deadline = self._mono() + timeout
        while self._mono() < deadline and not self._stop_requested.is_set():
            hb = self._inbox.heartbeat_rx is not None
            pose = self.source.latest() is not None
            # Our estimate of the onboard's clock means it has heard us too, so its estimate of
            # ours follows with our next heartbeat: the first commands are not refused for age.
            if hb and pose and self.onboard_clock() is not None:
                return None
            self._heartbeat()  # let the onboard see us while we wait
            time.sleep(0.05)
        if self._inbox.heartbeat_rx is None:
            return "no onboard heartbeat"
        if self.onboard_clock() is None:
            return "no clock exchange with the onboard (its heartbeats never echo ours)"
        if self.source.latest() is None:
            return "no mocap pose"
        return "interrupted"

    def onboard_disarmed(self) -> bool:
        """True while the newest onboard State says the robot is disarmed (False before one)."""
        with self._inbox.lock:
            state = self._inbox.state
        return state is not None and not state.armed

    def arm_onboard(self, timeout: float) -> bool:
        """Send ARM (with heartbeats) until the onboard's State shows it armed; the start-up arm
        of ``--arm``, never repeated later. False (logged) if not confirmed within ``timeout``."""
        publish = self.link.publisher(estop_key(self.robot_id), urgent=True, must_arrive=True)
        deadline = self._mono() + timeout
        while self._mono() < deadline and not self._stop_requested.is_set():
            with self._inbox.lock:
                state = self._inbox.state
            if (
                state is not None
                and state.mode not in BLOCKING_MODES
                and not self.onboard_disarmed()
            ):
                log.info("offboard: onboard armed (%s)", state.mode_reason)
                return True
            publish(self.sender.seal(EStop(EStopAction.ARM), time.time_ns()))
            self._heartbeat()
            time.sleep(ARM_RESEND_S)
        log.warning("offboard: --arm not confirmed by the onboard within %.1f s", timeout)
        return False

    def run(self) -> OffboardResult:
        """Follow the path until it is complete, a latched stop, a timeout or request_stop()."""
        wall0 = time.perf_counter()
        self._subscribe()
        self.source.start()
        try:
            missing = self.wait_ready(self.cfg.offboard.start_timeout_s)
            if missing is not None:
                return self._result(missing, wall0)
            if self.arm_at_start:
                self.arm_onboard(self.cfg.offboard.start_timeout_s)
            reason = self._loop()
            return self._result(reason, wall0)
        finally:
            self.source.stop()
            self._flush_rejections()

    def _loop(self) -> str:
        self.tracker.reset()
        self.controller.reset()
        self.clock.start()
        hold = self.cfg.offboard.stop_hold_s
        stop_at: float | None = None
        reason = "running"
        t_run0 = self._mono()
        while True:
            self.clock.tick()
            if self._stop_requested.is_set() and stop_at is None:
                self._stop_requested.clear()
                reason, stop_at = "interrupted", self._mono() + hold
            verdict = self.step(force_stop=stop_at is not None)
            now = self._mono()
            if stop_at is None:
                if verdict.latched:
                    reason = "completed" if verdict.cause == "complete" else verdict.reason
                    stop_at = now + hold
                elif now - t_run0 > self.seconds_max:
                    reason, stop_at = "timeout", now + hold
            if stop_at is not None:
                self._end_walk(now)
                if now >= stop_at or self._stop_requested.is_set():
                    return reason

    def step(self, force_stop: bool = False) -> Verdict:
        """One tick: fuse, (every control period) track and decide, supervise, publish.

        ``force_stop`` sends STOP whatever the verdict (the hold before the service exits).
        """
        now = self._mono()
        control = self._ticks % self.cfg.offboard.commands_per_period == 0 or self._cmd is None
        self._ticks += 1
        fused = self.fusion.step(self.source.latest(), now)
        pose = Pose2D(fused.x, fused.y, fused.yaw) if fused.valid else None
        if control and pose is not None:
            self._step = self.tracker.step(pose)
            self._cross_track = self.path.project_near(
                (pose.x, pose.y), self._step.index
            ).cross_track
            if self._recording:
                self._ct_sum2 += self._cross_track * self._cross_track
                self._ct_n += 1
            if self._step.completed and not self._completed:
                self._completed = True
                self._end_walk(now)
        with self._inbox.lock:
            hb_rx, state = self._inbox.heartbeat_rx, self._inbox.state
        walking = self._cmd is not None and state is not None and state.mode is Mode.WALK
        verdict = self.supervisor.check(
            now,
            fused.age_s if fused.valid else None,
            None if hb_rx is None else now - hb_rx,
            self._cross_track,
            self._completed,
            measured_xy=self.fusion.measured_xy if fused.valid else None,
            stride_m=max(abs(self._cmd.left_m), abs(self._cmd.right_m)) if walking else 0.0,  # type: ignore[union-attr]
        )
        blocked = state is not None and state.mode in BLOCKING_MODES
        if not verdict.ok:
            self.arm_gate.note_stop(verdict.cause)
        with self._inbox.lock:
            arms = self._inbox.arms
        if arms > self._arms_handled:
            self._arms_handled = arms
            self.arm_gate.armed_by_operator()
        hold = None
        if blocked:
            hold = ("onboard", f"onboard in {state.mode.name}")  # type: ignore[union-attr]
        else:
            waiting = self.arm_gate.hold(state is not None and not state.armed)
            hold = None if waiting is None else (ARM_CAUSE, waiting)
        if verdict.ok and hold is not None:
            cause, reason = hold
            verdict = Verdict(
                False,
                reason,
                cause,
                False,
                changed=self.last_verdict is None or self.last_verdict.reason != reason,
            )
            self.supervisor.last = verdict
        if verdict.changed and self.recorder is not None:
            self.recorder.write(
                "/supervisor",
                {
                    "ok": verdict.ok,
                    "cause": verdict.cause,
                    "reason": verdict.reason,
                    "latched": verdict.latched,
                },
            )
        if verdict.changed and verdict.cause == ARM_CAUSE:
            log.warning(
                "offboard: %s; commanding STOP until an operator arms (salamander arm)",
                verdict.reason,
            )
        elif verdict.changed:
            log.info("supervisor: %s", verdict.reason)
        self.last_verdict = verdict
        msg: Command = stop_message(None if verdict.ok else verdict.cause)
        if verdict.ok and not force_stop and pose is not None and self._step is not None:
            if control or self._cmd is None:
                self._cmd = self._decide(now, pose, self._step)
            msg = self._cmd
            self._sent_walk += 1
        else:
            self._cmd = None  # after a stop, resume with a fresh decision
            self._sent_stop += 1
            self._stops_by_cause[verdict.cause] = self._stops_by_cause.get(verdict.cause, 0) + 1
        wall = time.time_ns()
        self._publish_cmd(self.sender.seal(msg, wall))
        self._heartbeat(wall)
        if self.recorder is not None:
            self.recorder.write(
                "/cmd",
                {
                    "seq": self.sender.seq,
                    "left_m": msg.left_m,
                    "right_m": msg.right_m,
                    "spine_rad": msg.spine_rad,
                    "stop": msg.stop,
                },
                wall,
            )
            if control and pose is not None:
                self.recorder.write(
                    "/pose",
                    {
                        "x": fused.x,
                        "y": fused.y,
                        "yaw": fused.yaw,
                        "vx": fused.vx,
                        "vy": fused.vy,
                        "age_s": fused.age_s,
                        "stale": fused.stale,
                    },
                    wall,
                )
        return verdict

    def _decide(self, now: float, pose: Pose2D, step: TrackingStep) -> Command:
        out = self.controller.act(
            ControlInput(
                now, pose, step.window_robot, step.observation, self.path, step.index, self.period
            )
        )
        cmd = Command(out.left, out.right, out.spine)
        if self._walk_started is None:
            self._walk_started = now
            self._recording = True
        if self.recorder is not None:
            self.recorder.write(
                "/observation",
                {
                    "observation": step.observation,
                    "window_robot": step.window_robot,
                    "index": step.index,
                    "reward": step.reward,
                    "cross_track_m": self._cross_track,
                },
            )
        return cmd

    def _end_walk(self, now: float) -> None:
        if self._walk_ended is None and self._walk_started is not None:
            self._walk_ended = now
        self._recording = False

    def _echoes(self) -> tuple[Echo, ...]:
        with self._inbox.lock:
            return self.clocks.echoes()

    def _heartbeat(self, wall: int | None = None) -> None:
        hb = Heartbeat(Role.OFFBOARD, self._mono() - self._started, self._echoes())
        self._publish_hb(self.sender.seal(hb, time.time_ns() if wall is None else wall))

    # results -------------------------------------------------------------------------------
    def progress(self) -> dict[str, Any]:
        """A snapshot for people watching (read from another thread; values may be one tick
        apart): path fraction done, walking seconds, cross-track now and RMS so far (m, per
        control period), the onboard's mode and the supervisor's last reason."""
        step, started = self._step, self._walk_started
        n = len(self.path.points)
        with self._inbox.lock:
            state = self._inbox.state
        verdict = self.last_verdict
        end = self._walk_ended if self._walk_ended is not None else self._mono()
        return {
            "fraction": 0.0 if step is None else min(step.index / max(n - 1, 1), 1.0),
            "completed": self._completed,
            "elapsed_s": 0.0 if started is None else max(end - started, 0.0),
            "cross_track_m": self._cross_track,
            "rms_cross_track_m": (self._ct_sum2 / self._ct_n) ** 0.5 if self._ct_n else None,
            "mode": None if state is None else state.mode.name,
            "reason": None if verdict is None else verdict.reason,
        }

    def _result(self, reason: str, wall0: float) -> OffboardResult:
        xy = np.array(self._xy) if self._xy else np.zeros((0, 2))
        started, ended = self._walk_started, self._walk_ended
        duration = (
            0.0 if started is None else (ended if ended is not None else self._mono()) - started
        )
        metrics = tracking_metrics(self.path, xy, duration, self._completed, reason)
        with self._inbox.lock:
            state = self._inbox.state
            n_states, n_hb = self._inbox.states, self._inbox.heartbeats
        onboard: dict[str, Any] = {"states": n_states, "heartbeats": n_hb}
        if state is not None:
            onboard.update(
                mode=state.mode.name,
                mode_reason=state.mode_reason,
                clamp_count=state.clamp_count,
                rejections=dict(state.rejections),
                period_p99_s=state.period_p99_s,
                overruns=state.overruns,
            )
        fc = self.fusion.counters
        counters = {
            "commands_walk": self._sent_walk,
            "commands_stop": self._sent_stop,
            "stops_by_cause": dict(self._stops_by_cause),
            "mocap_samples": len(self._xy),
            "fusion": {
                "accepted": fc.accepted,
                "rejected_speed": fc.rejected_speed,
                "rejected_yaw": fc.rejected_yaw,
                "dropouts": fc.dropouts,
            },
            "offboard_rejections": {
                "state": dict(self._state_validator.rejections),
                "heartbeat": _sum_counts(self._hb_validator.rejections, self._hb_age_rejections),
            },
            "clock_overruns": getattr(self.clock, "overruns", 0),
            "onboard_clock": _clock_record(self.onboard_clock()),
            "mocap_clock_jumps": getattr(self.source, "clock_jumps", 0),
        }
        return OffboardResult(metrics, xy, onboard, counters, time.perf_counter() - wall0)


def _sum_counts(*counts: dict[str, int]) -> dict[str, int]:
    out: dict[str, int] = {}
    for c in counts:
        for k, n in c.items():
            out[k] = out.get(k, 0) + n
    return out


def _clock_record(est: OffsetEstimate | None) -> dict[str, Any] | None:
    if est is None:
        return None
    return {
        "offset_s": est.offset_ns / 1e9,
        "uncertainty_s": est.uncertainty_ns / 1e9,
        "rtt_s": est.rtt_ns / 1e9,
        "exchanges": est.samples,
        "jumps": est.jumps,
    }


def _state_record(msg: State, clock: OffsetEstimate | None = None) -> dict[str, Any]:
    return {
        "onboard_clock": _clock_record(clock),
        "mode": msg.mode.name,
        "reason": msg.mode_reason,
        "cmd_seq": msg.last_cmd_seq,
        "cmd_age_s": msg.last_cmd_age_s,
        "clamp_count": msg.clamp_count,
        "rejections": dict(msg.rejections),
        "sim_time_s": msg.sim_time_s,
        "period_p99_s": msg.period_p99_s,
        "stamp_ns": msg.header.stamp_ns,
        "measured": list(msg.measured),  # joint order of robot.yaml, rad
        "applied": list(msg.applied),
    }


def log_path(log_dir: str | Path, role: str = "offboard") -> Path:
    """A new MCAP file name in ``log_dir``: ``<role>-<UTC time>-<pid>.mcap``."""
    import os

    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    return Path(log_dir) / f"{role}-{stamp}-{os.getpid()}.mcap"


__all__ = ["OffboardResult", "OffboardService", "log_path"]
