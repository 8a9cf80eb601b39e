"""Spine oscillator, paper eq. 11-13: q_i(t) = a_i cos(2π f t + ϕ_i) + φ_i."""

from __future__ import annotations

import math

from onboard.locomotion.config import SpineConfig


class SpineOscillator:
    """Three-joint spine wave sharing the gait frequency; the offset φ comes from the command."""

    def __init__(self, cfg: SpineConfig) -> None:
        self.amplitudes = [float(a) for a in cfg.amplitudes_rad]
        self.phases = [float(p) + cfg.phase_lag_rad for p in cfg.phases_rad]
        self.weights = [float(w) for w in cfg.offset_weights]

    def angles(self, phase: float, offset: float, activity: float = 1.0) -> list[float]:
        """Spine joint angles (3) at gait ``phase`` (cycles) for the command offset φ (rad).

        ``activity`` in [0, 1] scales the oscillation, so standing still holds the spine at φ.
        """
        w = 2.0 * math.pi * phase
        return [
            activity * a * math.cos(w + p) + k * offset
            for a, p, k in zip(self.amplitudes, self.phases, self.weights, strict=True)
        ]
