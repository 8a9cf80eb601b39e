"""The high-level observation: the robot-frame window (eq. 2-3) and SAC-IC's integral term (eq. 4-5).

The layout is documented in docs/observation.md; bump OBSERVATION_VERSION when it changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from typedconfig import bounded, choice

OBSERVATION_VERSION = 2


@dataclass(frozen=True)
class ObservationConfig:
    """Observation scaling and the integral compensation of SAC-IC (eq. 4-5).

    The sums are in metre-steps (one term per control step); each axis is clipped to its bound
    against windup. When the window advances more than ``ic_reset_advance`` points in one update,
    the sums are reset (``ic_reset_mode: reset``) or multiplied by ``ic_decay`` (``decay``).
    """

    integral: bool = False
    position_scale: float = bounded(2.0, 1e-6, 1e6)
    ic_scale: float = bounded(2.0, 1e-6, 1e6)
    ic_bound_x: float = bounded(0.5, 0.0, 1e6)
    ic_bound_y: float = bounded(0.5, 0.0, 1e6)
    ic_reset_advance: int = bounded(3, 0, 1000)
    ic_reset_mode: str = choice("reset", ("reset", "decay"))
    ic_decay: float = bounded(0.5, 0.0, 1.0)


@dataclass(frozen=True)
class ObservationField:
    """One entry of the observation vector: value = quantity (in ``unit``) * ``scale``."""

    index: int
    name: str
    unit: str
    scale: float
    description: str


class ObservationBuilder:
    """Builds the float32 observation from the robot-frame window, holding the integral sums."""

    def __init__(self, cfg: ObservationConfig | None = None, n_points: int = 5) -> None:
        if n_points < 1:
            raise ValueError(f"n_points must be >= 1, got {n_points}")
        self.cfg = cfg if cfg is not None else ObservationConfig()
        self.n_points = n_points
        self._sx = 0.0
        self._sy = 0.0
        self.size = 2 * n_points + (2 if self.cfg.integral else 0)

    def reset(self) -> None:
        """Clear the integral sums (start of an episode or a run)."""
        self._sx = 0.0
        self._sy = 0.0

    @property
    def integral_sum(self) -> np.ndarray:
        """The current unscaled sums (sum x_1, sum y_1) in metre-steps (2,), a copy."""
        return np.array((self._sx, self._sy))

    def build(self, window_robot: np.ndarray, advanced: int = 0) -> np.ndarray:
        """Observation (``size``,) float32 from the window (n, 2) and the points just advanced."""
        w = np.asarray(window_robot, dtype=float)
        if w.shape != (self.n_points, 2):
            raise ValueError(f"window must have shape ({self.n_points}, 2), got {w.shape}")
        # Plain floats: on a 10-value vector numpy's per-call overhead dominates.
        flat = w.ravel().tolist()
        scale = self.cfg.position_scale
        values = [v * scale for v in flat]
        if self.cfg.integral:
            cfg = self.cfg
            sx, sy = self._sx, self._sy
            if advanced > cfg.ic_reset_advance:
                # A jump of the window (e.g. a shortcut) makes the old sum meaningless.
                if cfg.ic_reset_mode == "reset":
                    sx = sy = 0.0
                else:
                    sx *= cfg.ic_decay
                    sy *= cfg.ic_decay
            x1, y1 = flat[0], flat[1]
            if math.isfinite(x1) and math.isfinite(y1):
                bx, by = cfg.ic_bound_x, cfg.ic_bound_y
                sx = min(max(sx + x1, -bx), bx)
                sy = min(max(sy + y1, -by), by)
            self._sx, self._sy = sx, sy
            values.append(sx * cfg.ic_scale)
            values.append(sy * cfg.ic_scale)
        return np.array(values, dtype=np.float32)

    def layout(self) -> list[ObservationField]:
        """The documented table of the observation entries (names, units, scales)."""
        ps = self.cfg.position_scale
        fields = []
        for i in range(1, self.n_points + 1):
            for axis, word in (("x", "forward"), ("y", "left")):
                fields.append(
                    ObservationField(
                        len(fields),
                        f"{axis}{i}",
                        "m",
                        ps,
                        f"window point {i}, robot frame, {word} (eq. 3)",
                    )
                )
        if self.cfg.integral:
            for axis in ("x", "y"):
                bound = self.cfg.ic_bound_x if axis == "x" else self.cfg.ic_bound_y
                fields.append(
                    ObservationField(
                        len(fields),
                        f"sum_{axis}1",
                        "m·step",
                        self.cfg.ic_scale,
                        f"running sum of {axis}1 over control steps, clipped to ±{bound:g} (eq. 5)",
                    )
                )
        return fields
