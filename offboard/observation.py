"""The high-level observation: the robot-frame window (eq. 2-3) and SAC-IC's integral term.

Version 2 sums the first window point (eq. 4-5); version 3 sums the trunk's signed cross-track
error to the path, which is zero in steady state on any path followed exactly
(``ObservationConfig.version`` picks one). The layouts are documented in docs/observation.md;
add a version when one changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from typedconfig import bounded, choice

#: The newest observation version; ``ObservationConfig.version`` picks the one built.
OBSERVATION_VERSION = 3
#: Versions this code builds (and so the policies it can run).
OBSERVATION_VERSIONS = (2, 3)


@dataclass(frozen=True)
class ObservationConfig:
    """Observation scaling and the integral compensation of SAC-IC (eq. 4-5, or version 3's).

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
    # Which integral term (docs/observation.md): 2 sums the first window point (eq. 5), 3 sums
    # the trunk's signed cross-track error to the path, zero in steady state on any path.
    version: int = bounded(2, 2, 3)
    ic_bound_e: float = bounded(0.5, 0.0, 1e6)  # version 3: bound of the sum (m·step)
    ic_band_m: float = bounded(0.1, 0.0, 1e6)  # version 3: sum only while |error| <= this (m)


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
        if self.cfg.version not in OBSERVATION_VERSIONS:
            raise ValueError(
                f"observation version {self.cfg.version} is not built here; "
                f"use one of {OBSERVATION_VERSIONS}"
            )
        self.n_points = n_points
        self._sums = [0.0, 0.0] if self.cfg.version == 2 else [0.0]
        self.size = observation_size(self.cfg, n_points)

    def reset(self) -> None:
        """Clear the integral sums (start of an episode or a run)."""
        self._sums = [0.0] * len(self._sums)

    @property
    def integral_sum(self) -> np.ndarray:
        """The current unscaled sums in metre-steps, a copy: (sum x_1, sum y_1) in version 2,
        (sum e_y,) in version 3."""
        return np.array(self._sums)

    def build(
        self, window_robot: np.ndarray, advanced: int = 0, cross_track: float | None = None
    ) -> np.ndarray:
        """Observation (``size``,) float32 from the window (n, 2), the points just advanced and,
        in version 3 with IC, the trunk's signed cross-track error (m, left of the path +)."""
        w = np.asarray(window_robot, dtype=float)
        if w.shape != (self.n_points, 2):
            raise ValueError(f"window must have shape ({self.n_points}, 2), got {w.shape}")
        return self.build_flat(w.ravel().tolist(), advanced, cross_track)

    def build_flat(
        self, flat: list[float], advanced: int = 0, cross_track: float | None = None
    ) -> np.ndarray:
        """:meth:`build` from the window as the flat list x1, y1, ..., xn, yn of 2 n floats
        (unchecked: :class:`~offboard.tracker.PathTracker` builds it)."""
        # Plain floats: on a 10-value vector numpy's per-call overhead dominates.
        scale = self.cfg.position_scale
        values = [v * scale for v in flat]
        if not self.cfg.integral:
            return np.array(values, dtype=np.float32)
        cfg = self.cfg
        sums = self._sums
        if advanced > cfg.ic_reset_advance:
            # A jump of the window (e.g. a shortcut) makes the old sum meaningless.
            factor = 0.0 if cfg.ic_reset_mode == "reset" else cfg.ic_decay
            sums = [v * factor for v in sums]
        if cfg.version == 2:
            x1, y1 = flat[0], flat[1]
            if math.isfinite(x1) and math.isfinite(y1):
                bx, by = cfg.ic_bound_x, cfg.ic_bound_y
                sums = [min(max(sums[0] + x1, -bx), bx), min(max(sums[1] + y1, -by), by)]
        else:
            if cross_track is None:
                raise ValueError(
                    "observation version 3 with integral needs the trunk's cross-track error: "
                    "pass cross_track (PathTracker does)"
                )
            # e_y: where the path lies seen from the trunk, left + (the sign of y1).
            ey = -float(cross_track)
            # Conditional integration: far from the path the window already says where it is,
            # and summing a start offset would only wind the sum up.
            if math.isfinite(ey) and abs(ey) <= cfg.ic_band_m:
                b = cfg.ic_bound_e
                sums = [min(max(sums[0] + ey, -b), b)]
        self._sums = sums
        values.extend(v * cfg.ic_scale for v in sums)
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
        if self.cfg.integral and self.cfg.version == 2:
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
        elif self.cfg.integral:
            fields.append(
                ObservationField(
                    len(fields),
                    "sum_ey",
                    "m·step",
                    self.cfg.ic_scale,
                    "running sum of the path's lateral offset from the trunk (minus the signed "
                    f"cross-track error) while within ±{self.cfg.ic_band_m:g} m, "
                    f"clipped to ±{self.cfg.ic_bound_e:g}",
                )
            )
        return fields


def observation_size(cfg: ObservationConfig, n_points: int) -> int:
    """Entries of the observation: the window's 2 n, plus 2 (version 2) or 1 (version 3) with IC."""
    if not cfg.integral:
        return 2 * n_points
    return 2 * n_points + (2 if cfg.version == 2 else 1)


def mirror_indices(cfg: ObservationConfig, n_points: int) -> list[int]:
    """Entries that change sign when the scene is mirrored about the robot's sagittal plane:
    y1 .. yn, and the lateral integral (sum_y1 in version 2, sum_ey in version 3)."""
    ys = [2 * i + 1 for i in range(n_points)]
    if not cfg.integral:
        return ys
    return [*ys, 2 * n_points + 1] if cfg.version == 2 else [*ys, 2 * n_points]
