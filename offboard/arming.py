"""When the planner waits for an operator's arm before it commands walking again (pure).

The onboard decides arming; the planner only follows it and never arms by itself after start-up:
while the onboard's state says it is disarmed the planner sends STOP and reports "waiting for
arm". A supervisor stop whose cause is configured ``arm`` (``StopRecovery``) makes the planner
wait for an arm too, even though the onboard stayed armed: it resumes only once it has seen an
operator's ARM request on the e-stop key after that stop. Rules: ``docs/safety.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

from onboard.modes import RECOVERY_CHOICES, WAITING_FOR_ARM
from typedconfig import choice

#: The planner's cause code while it holds STOP for an arm.
CAUSE = "arm"


@dataclass(frozen=True)
class StopRecovery:
    """Per supervisor cause that clears by itself: ``auto`` (walk again when the cause clears) or
    ``arm`` (hold STOP until an operator arms). Latched causes always need a new run."""

    heartbeat: str = choice("auto", RECOVERY_CHOICES)
    pose: str = choice("auto", RECOVERY_CHOICES)
    corridor: str = choice("auto", RECOVERY_CHOICES)  # only when latch_corridor is false
    frozen: str = choice("auto", RECOVERY_CHOICES)  # only when latch_frozen is false

    def for_cause(self, cause: str) -> str:
        """The recovery of supervisor cause ``cause`` (``auto`` for causes not listed here)."""
        return str(getattr(self, cause, "auto"))


class ArmGate:
    """Holds the planner in STOP while the onboard is disarmed or an ``arm`` cause awaits an arm."""

    def __init__(self, recovery: StopRecovery | None = None) -> None:
        self.recovery = recovery or StopRecovery()
        self.pending: str | None = None  # the arm-recovery cause that stopped the robot

    def note_stop(self, cause: str) -> None:
        """A supervisor stop for ``cause`` happened this step."""
        if self.recovery.for_cause(cause) == "arm":
            self.pending = cause

    def armed_by_operator(self) -> None:
        """An operator's ARM request was seen: a pending ``arm`` cause is cleared."""
        self.pending = None

    def hold(self, onboard_disarmed: bool) -> str | None:
        """Why the planner must hold STOP now (None: it may command walking)."""
        if onboard_disarmed:
            return WAITING_FOR_ARM
        if self.pending is not None:
            return f"{WAITING_FOR_ARM} (stopped for {self.pending})"
        return None
