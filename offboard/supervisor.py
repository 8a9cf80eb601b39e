"""The offboard safety supervisor (pure): when must the planner stop the robot?

Stops on: path complete (latched), corridor exit (latched by default), onboard heartbeat lost,
pose stale. Latches clear only with :meth:`Supervisor.reset`; the other two clear by themselves
when fresh data returns. Rationale: ``docs/safety.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hal.config import bounded

OK = "ok"


@dataclass(frozen=True)
class SupervisorConfig:
    """Pose and heartbeat timeouts (s), corridor half-width (m), corridor latch."""

    mocap_timeout: float = bounded(0.1, 0.001, 10.0)
    heartbeat_timeout: float = bounded(0.5, 0.01, 30.0)
    corridor_m: float = bounded(0.5, 0.01, 100.0)
    latch_corridor: bool = True


@dataclass(frozen=True)
class Verdict:
    """``ok`` false means send STOP commands; ``reason`` says why; ``latched`` needs a reset.

    ``cause`` is a stable code (``ok``, ``complete``, ``corridor``, ``heartbeat``, ``pose``);
    ``changed`` is true when the cause differs from the previous check (log those).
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

    def __init__(self, cfg: SupervisorConfig | None = None) -> None:
        self.cfg = cfg or SupervisorConfig()
        self._latch: tuple[str, str] | None = None  # (cause, reason)
        self._latched_at: float | None = None
        self.last = Verdict(True, OK)

    @property
    def latched_at(self) -> float | None:
        """Time (s) at which the current latch was set, or None."""
        return self._latched_at

    def reset(self) -> None:
        """Clear the corridor and completion latches (an operator decision, or a new path)."""
        self._latch = None
        self._latched_at = None

    def check(
        self,
        now: float,
        pose_age_s: float | None,
        heartbeat_age_s: float | None,
        cross_track_m: float | None,
        path_completed: bool,
    ) -> Verdict:
        """The verdict for this step; None ages mean "never received", None cross-track "unknown"."""
        cause, reason, latched = self._evaluate(
            now, pose_age_s, heartbeat_age_s, cross_track_m, path_completed
        )
        verdict = Verdict(cause == OK, reason, cause, latched, changed=cause != self.last.cause)
        self.last = verdict
        return verdict

    def _evaluate(
        self,
        now: float,
        pose_age_s: float | None,
        heartbeat_age_s: float | None,
        cross_track_m: float | None,
        path_completed: bool,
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
        if self._latch is not None:
            return self._latch[0], self._latch[1], True
        if corridor_reason is not None:
            return "corridor", corridor_reason, False
        if _age_exceeds(heartbeat_age_s, cfg.heartbeat_timeout):
            text = f"onboard heartbeat lost ({_age_text(heartbeat_age_s)}; timeout {cfg.heartbeat_timeout} s)"
            return "heartbeat", text, False
        if _age_exceeds(pose_age_s, cfg.mocap_timeout):
            text = f"pose stale ({_age_text(pose_age_s)}; timeout {cfg.mocap_timeout} s)"
            return "pose", text, False
        return OK, OK, False

    def _set_latch(self, cause: str, reason: str, now: float) -> None:
        self._latch = (cause, reason)
        self._latched_at = now
