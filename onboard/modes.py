"""The onboard mode machine (pure: time and inputs are arguments).

STAND (start-up, disarmed) -> an operator arms -> WALK on fresh commands -> SAFE_STOP when
commands go stale, the link is lost or a STOP command arrives -> WALK again on fresh commands (or,
for a cause configured ``arm``, only after the operator arms again). ESTOP and FAULT are latched:
ESTOP until an explicit reset, FAULT until a reset once the fault has cleared; both then return to
STAND disarmed, so a reset alone never restarts motion. Rules and rationale: ``docs/safety.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from typedconfig import bounded, choice
from wire.command import STOP, LocomotionCommand
from wire.protocol.messages import Mode

__all__ = [
    "DISARMED",
    "RECOVERY_CHOICES",
    "WAITING_FOR_ARM",
    "Mode",
    "ModeConfig",
    "ModeDecision",
    "ModeEvent",
    "ModeMachine",
    "SafeStopRecovery",
    "reason_is_disarmed",
]

#: Every reason given while the robot is disarmed starts with this (State carries it).
DISARMED = "disarmed"
WAITING_FOR_ARM = "waiting for arm"
RECOVERY_CHOICES = ("auto", "arm")
#: The reason of a SAFE_STOP entered for a STOP command (``: <cause>`` follows when one is given).
STOP_REASON = "stop command"


@dataclass(frozen=True)
class SafeStopRecovery:
    """How the robot leaves SAFE_STOP, per cause: ``auto`` (fresh commands resume walking) or
    ``arm`` (the cause disarms the robot; walking needs an operator's arm first)."""

    command_stale: str = choice("auto", RECOVERY_CHOICES)
    link_lost: str = choice("auto", RECOVERY_CHOICES)
    stop_command: str = choice("auto", RECOVERY_CHOICES)
    command_not_finite: str = choice("auto", RECOVERY_CHOICES)

    def for_cause(self, cause: str) -> str:
        """The recovery of a SAFE_STOP cause as it appears in the reason (``command stale``)."""
        return str(getattr(self, cause.replace(" ", "_")))


@dataclass(frozen=True)
class ModeConfig:
    """Watchdog timeout (s), e-stop torque policy, SAFE_STOP recovery per cause, event history."""

    cmd_timeout: float = bounded(0.25, 0.01, 5.0)
    estop_torque_off: bool = False
    history: int = bounded(64, 1, 100_000)
    recovery: SafeStopRecovery = field(default_factory=SafeStopRecovery)


@dataclass(frozen=True)
class ModeEvent:
    """A mode change at time ``t`` (s, loop time) with the reason for it.

    Arming and disarming without a mode change are events too (``previous == mode``).
    """

    t: float
    previous: Mode
    mode: Mode
    reason: str


@dataclass(frozen=True)
class ModeDecision:
    """What the loop does this tick.

    ``command_to_apply`` goes to the locomotion controller (STOP outside WALK: the controller ramps
    strides to zero and the spine to neutral). ``hold_position`` asks the loop to keep the last
    joint targets instead of running the controller (ESTOP, FAULT). ``event`` is set on a change.
    """

    mode: Mode
    reason: str
    command_to_apply: LocomotionCommand
    torque_on: bool
    hold_position: bool
    event: ModeEvent | None = None


class ModeMachine:
    """Decides the onboard mode each tick from command freshness, arming, e-stop, reset, faults."""

    def __init__(self, cfg: ModeConfig | None = None) -> None:
        self.cfg = cfg or ModeConfig()
        self.mode = Mode.STAND
        self.armed = False
        self.reason = f"{DISARMED}: {WAITING_FOR_ARM}"
        self.since = 0.0
        self.events: deque[ModeEvent] = deque(maxlen=self.cfg.history)

    def is_fresh(self, now: float, last_command_time: float | None) -> bool:
        """True if a command accepted at ``last_command_time`` is younger than ``cmd_timeout``."""
        return last_command_time is not None and now - last_command_time <= self.cfg.cmd_timeout

    def time_in_mode(self, now: float) -> float:
        """Seconds since the last mode change."""
        return now - self.since

    def update(
        self,
        now: float,
        command_fresh: bool,
        command: LocomotionCommand | None,
        estop: bool,
        reset: bool,
        fault: str | None,
        *,
        link_lost: bool = False,
        arm: bool = False,
        stop_detail: str | None = None,
    ) -> ModeDecision:
        """Advance one tick; ``estop``/``reset``/``arm`` are requests received since the last tick.

        ``stop_detail`` is the sender's reason for a STOP command (reason ``stop command: <it>``).
        """
        mode, reason, armed = self._next(
            command_fresh, command, estop, reset, fault, link_lost, arm, stop_detail
        )
        event = None
        if mode != self.mode or armed != self.armed:
            event = ModeEvent(now, self.mode, mode, reason)
            self.events.append(event)
            if mode != self.mode:
                self.since = now
        self.mode, self.reason, self.armed = mode, reason, armed
        return self._decision(command, event)

    def _next(
        self,
        fresh: bool,
        command: LocomotionCommand | None,
        estop: bool,
        reset: bool,
        fault: str | None,
        link_lost: bool,
        arm: bool,
        stop_detail: str | None = None,
    ) -> tuple[Mode, str, bool]:
        current = (self.mode, self.reason, self.armed)
        # Latches first, in order of severity; a latch is released on this tick disarmed, and an
        # arm on that same tick is ignored, so a release and an arm are always two acts.
        if fault is not None:
            return current if self.mode == Mode.FAULT else (Mode.FAULT, f"fault: {fault}", False)
        if self.mode == Mode.FAULT:
            # Only a reset leaves FAULT; an e-stop requested at the same time must not be lost.
            if not reset:
                return current
            if estop:
                return Mode.ESTOP, "e-stop", False
            return Mode.STAND, _disarmed("reset after the fault cleared"), False
        if estop:
            return current if self.mode == Mode.ESTOP else (Mode.ESTOP, "e-stop", False)
        if self.mode == Mode.ESTOP:
            return (Mode.STAND, _disarmed("reset after e-stop"), False) if reset else current
        mode, reason, armed = current
        if arm and not armed:
            armed, reason = True, "armed"
        stop_cause = self._stop_cause(fresh, command, link_lost)
        if stop_cause is not None:
            if mode != Mode.WALK:
                return mode, reason, armed
            recovery = self.cfg.recovery.for_cause(stop_cause)
            if stop_cause == STOP_REASON and stop_detail:
                stop_cause = f"{STOP_REASON}: {stop_detail}"
            if recovery == "arm":
                return Mode.SAFE_STOP, _disarmed(stop_cause), False
            return Mode.SAFE_STOP, stop_cause, armed
        if mode == Mode.WALK:
            return current
        if not armed:
            return mode, reason, armed
        return Mode.WALK, "fresh command", True

    @staticmethod
    def _stop_cause(fresh: bool, command: LocomotionCommand | None, link_lost: bool) -> str | None:
        if link_lost or not fresh or command is None:
            return "link lost" if link_lost else "command stale"
        if not _finite(command):
            return "command not finite"
        if command.is_stop:
            return STOP_REASON
        return None

    def _decision(self, command: LocomotionCommand | None, event: ModeEvent | None) -> ModeDecision:
        if self.mode == Mode.WALK:
            return ModeDecision(self.mode, self.reason, command, True, False, event)  # type: ignore[arg-type]
        if self.mode == Mode.ESTOP:
            torque = not self.cfg.estop_torque_off
            return ModeDecision(self.mode, self.reason, STOP, torque, True, event)
        if self.mode == Mode.FAULT:
            return ModeDecision(self.mode, self.reason, STOP, False, True, event)
        return ModeDecision(self.mode, self.reason, STOP, True, False, event)


def reason_is_disarmed(reason: str) -> bool:
    """True if a State's ``mode_reason`` says the robot is disarmed (how other processes tell)."""
    return reason.startswith(DISARMED)


def _disarmed(why: str) -> str:
    return f"{DISARMED}: {why}, {WAITING_FOR_ARM}"


def _finite(cmd: LocomotionCommand) -> bool:
    return math.isfinite(cmd.left) and math.isfinite(cmd.right) and math.isfinite(cmd.spine)
