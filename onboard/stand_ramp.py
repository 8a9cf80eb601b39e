"""Soft start (pure): from the pose measured at enable to the stand pose, smoothly, within the rate limit.

After torque comes on the joints hold where they are. The onboard loop then blends its targets
from that measured pose to the stand pose along a quintic ``s(x) = 10x^3 - 15x^4 + 6x^5`` (zero
speed and acceleration at both ends) over ``stand.ramp_s`` seconds (0: as fast as the rate limits allow), stretched if needed so no
joint is asked to move faster than its rate limit, and takes no gait command before the blend is
complete. The HAL's clamp still holds underneath; a joint that starts outside its limits follows
the blend inwards (the clamp allows targets between where it is and its limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typedconfig import bounded

#: peak of ds/dx for the quintic blend
PEAK_SLOPE = 15.0 / 8.0


@dataclass(frozen=True)
class StandRampConfig:
    """How long the move from the enable pose to the stand pose takes at least (s)."""

    ramp_s: float = bounded(2.0, 0.0, 60.0)


def smoothstep(x: float) -> float:
    """Quintic blend of ``x`` clipped to [0, 1]: 0 -> 0, 1 -> 1, flat at both ends."""
    x = min(max(x, 0.0), 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


class StandRamp:
    """Blends joint targets from a start pose to the stand pose; restarted at every enable."""

    def __init__(self, seconds: float, max_speed: np.ndarray) -> None:
        if seconds < 0.0:
            raise ValueError(f"stand ramp time must be >= 0 s, got {seconds}")
        self.seconds = float(seconds)
        self.max_speed = np.asarray(max_speed, dtype=float)
        self._q0: np.ndarray | None = None
        self._t0: float | None = None
        self._duration = 0.0
        self._done = True

    def restart(self, q0: np.ndarray) -> None:
        """Start a new blend from ``q0`` (the measured pose); its clock starts at the next blend."""
        self._q0 = np.asarray(q0, dtype=float).copy()
        self._t0 = None
        self._done = False

    def done(self) -> bool:
        """True once the blend reached the stand pose (or none was started)."""
        return self._done

    @property
    def duration(self) -> float:
        """Length of the running blend (s): the configured time, stretched to the rate limit."""
        return self._duration

    def blend(self, t: float, stand: np.ndarray) -> np.ndarray:
        """Targets at loop time ``t`` on the way from the start pose to ``stand``."""
        stand = np.asarray(stand, dtype=float)
        if self._done or self._q0 is None:
            return stand
        if self._t0 is None:
            self._t0 = t
            # Stretch so the blend's peak speed stays within every joint's rate limit.
            need = PEAK_SLOPE * np.abs(stand - self._q0) / self.max_speed
            self._duration = max(self.seconds, float(need.max(initial=0.0)))
        x = (t - self._t0) / self._duration if self._duration > 0.0 else 1.0
        if x >= 1.0:
            self._done = True
            return stand
        return self._q0 + smoothstep(x) * (stand - self._q0)
