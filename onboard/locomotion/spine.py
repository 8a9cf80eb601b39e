"""Spine oscillator, paper eq. 11-13: q_i(t) = a_i cos(2π f t + ϕ_i) + φ_i."""

from __future__ import annotations

import numpy as np

from onboard.locomotion.config import SpineConfig


class SpineOscillator:
    """Three-joint travelling spine wave sharing the gait frequency, offset set by the command."""

    def __init__(self, cfg: SpineConfig) -> None:
        self.amplitudes = np.asarray(cfg.amplitudes_rad, float)
        self.phases = np.asarray(cfg.phases_rad, float) + cfg.phase_lag_rad
        self.weights = np.asarray(cfg.offset_weights, float)

    def angles(self, phase: float, offset: float, activity: float = 1.0) -> np.ndarray:
        """Spine joint angles (3,) at gait ``phase`` (cycles) for the command offset φ (rad).

        ``activity`` in [0, 1] scales the oscillation, so standing still holds the spine at φ.
        """
        wave = self.amplitudes * np.cos(2.0 * np.pi * phase + self.phases)
        return activity * wave + self.weights * offset
