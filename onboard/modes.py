"""The onboard mode machine (pure: time and inputs are arguments).

STAND (start-up) -> WALK on fresh commands -> SAFE_STOP when commands go stale, the link is lost
or a STOP command arrives -> WALK again on fresh commands. ESTOP and FAULT are latched: ESTOP until
an explicit reset, FAULT until a reset once the fault has cleared; both then return to STAND, and
WALK needs a fresh command after that. Rules and rationale: ``docs/safety.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from hal.config import bounded
from onboard.locomotion.command import STOP, LocomotionCommand
from onboard.protocol.messages import Mode

__all__ = ["Mode", "ModeConfig", "ModeDecision", "ModeEvent", "ModeMachine"]


@dataclass(frozen=True)
class ModeConfig:
    """Watchdog timeout (s), e-stop torque policy and how many mode events to keep."""

    cmd_timeout: float = bounded(0.25, 0.01, 5.0)
    estop_torque_off: bool = False
    history: int = bounded(64, 1, 100_000)


@dataclass(frozen=True)
class ModeEvent:
    """A mode change at time ``t`` (s, loop time) with the reason for it."""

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
    """Decides the onboard mode each tick from command freshness, e-stop, reset and faults."""

    def __init__(self, cfg: ModeConfig | None = None) -> None:
        self.cfg = cfg or ModeConfig()
        self.mode = Mode.STAND
        self.reason = "start-up"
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
    ) -> ModeDecision:
        """Advance one tick; ``estop``/``reset`` are requests received since the last tick."""
        mode, reason = self._next(command_fresh, command, estop, reset, fault, link_lost)
        event = None
        if mode != self.mode:
            event = ModeEvent(now, self.mode, mode, reason)
            self.events.append(event)
            self.mode, self.reason, self.since = mode, reason, now
        return self._decision(command, event)

    def _next(
        self,
        fresh: bool,
        command: LocomotionCommand | None,
        estop: bool,
        reset: bool,
        fault: str | None,
        link_lost: bool,
    ) -> tuple[Mode, str]:
        current = (self.mode, self.reason)
        # Latches first, in order of severity; a latch is released on this tick, walking waits
        # for the next one so the reset shows as its own event.
        if fault is not None:
            return current if self.mode == Mode.FAULT else (Mode.FAULT, f"fault: {fault}")
        if self.mode == Mode.FAULT:
            # Only a reset leaves FAULT; an e-stop requested at the same time must not be lost.
            if not reset:
                return current
            return (
                (Mode.ESTOP, "e-stop") if estop else (Mode.STAND, "reset after the fault cleared")
            )
        if estop:
            return current if self.mode == Mode.ESTOP else (Mode.ESTOP, "e-stop")
        if self.mode == Mode.ESTOP:
            return (Mode.STAND, "reset after e-stop") if reset else current
        if link_lost or not fresh or command is None:
            cause = "link lost" if link_lost else "command stale"
            return (Mode.SAFE_STOP, cause) if self.mode == Mode.WALK else current
        if not _finite(command):
            return (Mode.SAFE_STOP, "command not finite") if self.mode == Mode.WALK else current
        if command.is_stop:
            return (Mode.SAFE_STOP, "stop command") if self.mode == Mode.WALK else current
        return current if self.mode == Mode.WALK else (Mode.WALK, "fresh command")

    def _decision(self, command: LocomotionCommand | None, event: ModeEvent | None) -> ModeDecision:
        if self.mode == Mode.WALK:
            return ModeDecision(self.mode, self.reason, command, True, False, event)  # type: ignore[arg-type]
        if self.mode == Mode.ESTOP:
            torque = not self.cfg.estop_torque_off
            return ModeDecision(self.mode, self.reason, STOP, torque, True, event)
        if self.mode == Mode.FAULT:
            return ModeDecision(self.mode, self.reason, STOP, False, True, event)
        return ModeDecision(self.mode, self.reason, STOP, True, False, event)


def _finite(cmd: LocomotionCommand) -> bool:
    return math.isfinite(cmd.left) and math.isfinite(cmd.right) and math.isfinite(cmd.spine)
