"""The offboard safety supervisor (pure): when must the planner stop the robot?

Stops on: path complete (latched), corridor exit (latched by default), mocap frozen (latched by
default: while the robot walks with a stride of at least ``frozen_min_stride_m``, the measured
position has moved less than ``frozen_distance_m`` in ``frozen_time_s``), onboard heartbeat
lost, pose stale. Latches clear only with :meth:`Supervisor.reset`; the others clear by
themselves when fresh data returns. When none of them stops the robot, the onboard's own state
still may: while it is in ESTOP or FAULT (latched onboard until an operator resets it) the
planner holds STOP, so the robot does not walk off the instant the e-stop is reset, and while it
is disarmed, or a cause whose recovery is ``arm`` stopped it, the planner waits for an operator's
arm (:class:`offboard.arming.ArmGate`). Rationale: ``docs/safety.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from offboard.arming import CAUSE as ARM_CAUSE
from offboard.arming import ArmGate, StopRecovery
from typedconfig import bounded
from wire.protocol import Mode

OK = "ok"
#: The cause while the onboard is in a mode that refuses walking.
ONBOARD_CAUSE = "onboard"
#: Onboard modes in which walking commands make no sense: the planner holds STOP until they clear.
BLOCKING_MODES = (Mode.ESTOP, Mode.FAULT)
# Causes whose reason can change while the cause stays (a new mode, a new pending arm cause).
_HOLD_CAUSES = (ONBOARD_CAUSE, ARM_CAUSE)


@dataclass(frozen=True)
class SupervisorConfig:
    """Pose and heartbeat timeouts (s), corridor half-width (m) and latch, frozen-mocap rule."""

    mocap_timeout: float = bounded(0.1, 0.001, 10.0)
    heartbeat_timeout: float = bounded(0.5, 0.01, 30.0)
    corridor_m: float = bounded(0.5, 0.01, 100.0)
    latch_corridor: bool = True
    frozen_distance_m: float = bounded(0.005, 0.0001, 1.0)
    frozen_time_s: float = bounded(1.0, 0.05, 30.0)
    frozen_min_stride_m: float = bounded(0.02, 0.001, 1.0)
    latch_frozen: bool = True


@dataclass(frozen=True)
class Verdict:
    """``ok`` false means send STOP commands; ``reason`` says why; ``latched`` needs a reset.

    ``cause`` is a stable code (``ok``, ``complete``, ``corridor``, ``frozen``, ``heartbeat``,
    ``pose``, ``onboard``, ``arm``);
    ``changed`` is true when the cause differs from the previous check, or for ``onboard`` and
    ``arm`` when the reason does (log those).
    """

    ok: bool
    reason: str
    cause: str = OK
    latched: bool = False
    changed: bool = False


def _age_exceeds(age: float | None, limit: float) -> bool:
    return age is None or not math.isfinite(age) or age > limit


def _age_text(age: float | None) -> str:
    return "never received" if age is None else f"{age:.3f} s old"


class Supervisor:
    """Applies the stop rules each planner step and holds the latches."""

    def __init__(
        self, cfg: SupervisorConfig | None = None, recovery: StopRecovery | None = None
    ) -> None:
        self.cfg = cfg or SupervisorConfig()
        self.arm_gate = ArmGate(recovery)
        self._arm_requests = 0
        self._latch: tuple[str, str] | None = None  # (cause, reason)
        self._latched_at: float | None = None
        self._track: deque[tuple[float, float, float]] = deque()  # (t, x, y) while walking
        self._last = Verdict(True, OK)

    @property
    def last(self) -> Verdict:
        """The verdict of the latest :meth:`check` (ok before the first)."""
        return self._last

    @property
    def latched_at(self) -> float | None:
        """Time (s) at which the current latch was set, or None."""
        return self._latched_at

    def reset(self) -> None:
        """Clear the corridor and completion latches (an operator decision, or a new path)."""
        self._latch = None
        self._latched_at = None
        self._track.clear()

    def check(
        self,
        now: float,
        pose_age_s: float | None,
        heartbeat_age_s: float | None,
        cross_track_m: float | None,
        path_completed: bool,
        *,
        measured_xy: tuple[float, float] | None = None,
        stride_m: float = 0.0,
        onboard_mode: Mode | None = None,
        onboard_armed: bool = True,
        arm_requests: int = 0,
    ) -> Verdict:
        """The verdict for this step; None ages mean "never received", None cross-track "unknown".

        ``measured_xy`` is the last measured position (m, not a prediction) and ``stride_m`` the
        larger stride the robot is walking with (0 when it is not walking). ``onboard_mode`` and
        ``onboard_armed`` come from the onboard's newest State (None: none received yet);
        ``arm_requests`` counts the operators' ARM requests seen so far.
        """
        frozen = self._frozen(now, measured_xy, stride_m)
        cause, reason, latched = self._evaluate(
            now, pose_age_s, heartbeat_age_s, cross_track_m, path_completed, frozen
        )
        gate = self.arm_gate
        if cause != OK:
            gate.note_stop(cause)
        if arm_requests > self._arm_requests:
            self._arm_requests = arm_requests
            gate.armed_by_operator()
        if cause == OK:
            if onboard_mode in BLOCKING_MODES:
                cause, reason = ONBOARD_CAUSE, f"onboard in {onboard_mode.name}"  # type: ignore[union-attr]
            else:
                waiting = gate.hold(not onboard_armed)
                if waiting is not None:
                    cause, reason = ARM_CAUSE, waiting
        last = self._last
        changed = cause != last.cause or (cause in _HOLD_CAUSES and reason != last.reason)
        verdict = Verdict(cause == OK, reason, cause, latched, changed=changed)
        self._last = verdict
        return verdict

    def _evaluate(
        self,
        now: float,
        pose_age_s: float | None,
        heartbeat_age_s: float | None,
        cross_track_m: float | None,
        path_completed: bool,
        frozen_reason: str | None,
    ) -> tuple[str, str, bool]:
        cfg = self.cfg
        if path_completed and self._latch is None:
            self._set_latch("complete", "path complete", now)
        corridor_reason = None
        if cross_track_m is not None and not abs(cross_track_m) <= cfg.corridor_m:  # NaN: outside
            corridor_reason = (
                f"left the corridor: |cross-track| {abs(cross_track_m):.3f} m > {cfg.corridor_m} m"
            )
            if cfg.latch_corridor and self._latch is None:
                self._set_latch("corridor", corridor_reason, now)
        if frozen_reason is not None and cfg.latch_frozen and self._latch is None:
            self._set_latch("frozen", frozen_reason, now)
        if self._latch is not None:
            return self._latch[0], self._latch[1], True
        if corridor_reason is not None:
            return "corridor", corridor_reason, False
        if frozen_reason is not None:
            return "frozen", frozen_reason, False
        if _age_exceeds(heartbeat_age_s, cfg.heartbeat_timeout):
            text = f"onboard heartbeat lost ({_age_text(heartbeat_age_s)}; timeout {cfg.heartbeat_timeout} s)"
            return "heartbeat", text, False
        if _age_exceeds(pose_age_s, cfg.mocap_timeout):
            text = f"pose stale ({_age_text(pose_age_s)}; timeout {cfg.mocap_timeout} s)"
            return "pose", text, False
        return OK, OK, False

    def _frozen(self, now: float, xy: tuple[float, float] | None, stride_m: float) -> str | None:
        cfg = self.cfg
        if xy is None or not abs(stride_m) >= cfg.frozen_min_stride_m:
            self._track.clear()  # the rule needs walking over the whole window
            return None
        track = self._track
        track.append((now, float(xy[0]), float(xy[1])))
        # Keep the newest sample that is at least frozen_time_s old as the window's start.
        while len(track) > 1 and now - track[1][0] >= cfg.frozen_time_s:
            track.popleft()
        t0, x0, y0 = track[0]
        if now - t0 < cfg.frozen_time_s:
            return None
        # Walking, the newest sample is the first one far enough: most steps end here.
        far = cfg.frozen_distance_m
        if any(math.hypot(x - x0, y - y0) >= far for _, x, y in reversed(track)):
            return None
        moved = max(math.hypot(x - x0, y - y0) for _, x, y in track)
        return (
            f"mocap frozen: the pose moved {moved * 1e3:.1f} mm in {now - t0:.2f} s while walking "
            f"with stride {abs(stride_m):.3f} m (needs {cfg.frozen_distance_m * 1e3:.1f} mm)"
        )

    def _set_latch(self, cause: str, reason: str, now: float) -> None:
        self._latch = (cause, reason)
        self._latched_at = now
