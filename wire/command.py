"""The high-level command: the paper's action a = (l_left, l_right, phi) (eq. 6)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from typedconfig.fields import bounded


@dataclass(frozen=True)
class CommandLimits:
    """Allowed command ranges: stride lengths (m, negative walks backward) and spine offset (rad)."""

    stride_min: float = bounded(-0.08, -0.2, 0.0)
    stride_max: float = bounded(0.08, 0.0, 0.2)
    spine_max: float = bounded(0.3, 0.0, 0.6)

    def clip(self, cmd: LocomotionCommand) -> LocomotionCommand:
        """The nearest command inside the ranges (non-finite fields become 0)."""

        def c(v: float, lo: float, hi: float) -> float:
            return min(max(v, lo), hi) if math.isfinite(v) else 0.0

        return LocomotionCommand(
            c(cmd.left, self.stride_min, self.stride_max),
            c(cmd.right, self.stride_min, self.stride_max),
            c(cmd.spine, -self.spine_max, self.spine_max),
        )

    def contains(self, cmd: LocomotionCommand) -> bool:
        """True when every field is finite and inside its range."""
        return (
            all(math.isfinite(v) for v in (cmd.left, cmd.right, cmd.spine))
            and self.stride_min <= cmd.left <= self.stride_max
            and self.stride_min <= cmd.right <= self.stride_max
            and abs(cmd.spine) <= self.spine_max
        )


@dataclass(frozen=True)
class LocomotionCommand:
    """Left/right stride lengths (m) and spine offset phi (rad).

    ``left > right`` turns the robot right, as in the paper. A positive ``spine`` bends every spine
    joint to the left (+z), which on this robot also turns it right (measured by `salamander walk`).
    """

    left: float = 0.0
    right: float = 0.0
    spine: float = 0.0

    @property
    def is_stop(self) -> bool:
        """True for the standing command (no stride, neutral spine)."""
        return self.left == 0.0 and self.right == 0.0 and self.spine == 0.0


STOP = LocomotionCommand()
