"""Walking gait: leg phases (paper eq. 14), foot trajectories and the coordinated body shift.

Pure functions of the gait phase; the phase itself is ``frequency * t`` (time is an input).
Leg phase convention: a leg swings for leg phase in [0, 1 - duty) and is in stance for the rest.
Plain floats over the four legs: numpy's per-call overhead would dominate at this size.
"""

from __future__ import annotations

import math

from onboard.locomotion.config import GaitConfig
from onboard.locomotion.kinematics import LEG_ORDER

IS_LEFT = tuple(leg[0] == "L" for leg in LEG_ORDER)


def leg_phases(phase: float, cfg: GaitConfig) -> list[float]:
    """Each leg's phase in [0, 1) (LEG_ORDER) for the global gait phase ``phase`` (cycles)."""
    return [(phase - cfg.phase_offsets[leg]) % 1.0 for leg in LEG_ORDER]


def foot_offset(
    leg_phase: float, stride: float, lift: float, duty: float
) -> tuple[float, float, bool]:
    """Foot displacement (dx, dz) m from nominal in the girdle frame, and whether in stance.

    In stance the foot sweeps from +L/2 to -L/2 at constant speed (``stride`` L is signed, so a
    negative stride walks backward); in swing it returns along a cycloid (zero velocity at lift-off
    and touch-down) with a sine lift of height ``lift``.
    """
    swing_len = 1.0 - duty
    if leg_phase < swing_len:
        s = leg_phase / swing_len
        cyc = s - math.sin(2.0 * math.pi * s) / (2.0 * math.pi)
        return stride * (cyc - 0.5), lift * math.sin(math.pi * s), False
    s = (leg_phase - swing_len) / duty
    return stride * (0.5 - s), 0.0, True


class BodyShift:
    """Body shift (m) that moves the centre of mass into each support triangle before a foot lifts.

    While leg i swings, the other three feet support the robot and the critical edge is the
    diagonal joining the two legs beside it; the target shift is ``body_shift_m`` along that
    diagonal's normal, away from leg i. The four targets (one per mid-swing) are joined by the
    smoothest periodic curve through them (a trigonometric fit of harmonics 1 and 2), so the body
    sways without jerks. ``body_shift_lead`` (cycles) starts the shift early to cover servo lag.
    """

    def __init__(self, nominal_xy: list[tuple[float, float]], cfg: GaitConfig) -> None:
        centre = [sum(p[0] for p in nominal_xy) / 4.0, sum(p[1] for p in nominal_xy) / 4.0]
        idx = {leg: k for k, leg in enumerate(LEG_ORDER)}
        opposite = {"LF": "RH", "RH": "LF", "RF": "LH", "LH": "RF"}
        mid = 0.5 * (1.0 - cfg.duty_factor) - cfg.body_shift_lead
        rows, targets = [], []
        for leg in LEG_ORDER:
            # The diagonal not containing this leg joins the two legs beside it.
            a, b = [nominal_xy[idx[k]] for k in LEG_ORDER if k not in (leg, opposite[leg])]
            nx, ny = -(b[1] - a[1]), b[0] - a[0]
            norm = math.hypot(nx, ny)
            nx, ny = nx / norm, ny / norm
            px, py = nominal_xy[idx[leg]]
            if nx * (px - centre[0]) + ny * (py - centre[1]) > 0.0:
                nx, ny = -nx, -ny  # point away from the lifted foot
            phi = 2.0 * math.pi * (cfg.phase_offsets[leg] + mid)
            rows.append([1.0, math.cos(phi), math.sin(phi), math.cos(2 * phi), math.sin(2 * phi)])
            targets.append((cfg.body_shift_m * nx, cfg.body_shift_m * ny))
        import numpy as np  # only at construction

        coef, *_ = np.linalg.lstsq(np.array(rows), np.array(targets), rcond=None)
        self._coef = coef.tolist()  # (5, 2)

    def __call__(self, phase: float) -> tuple[float, float]:
        """Shift (x, y) of the body relative to the feet at gait ``phase`` (cycles)."""
        phi = 2.0 * math.pi * phase
        basis = (1.0, math.cos(phi), math.sin(phi), math.cos(2 * phi), math.sin(2 * phi))
        c = self._coef
        return (
            sum(b * c[i][0] for i, b in enumerate(basis)),
            sum(b * c[i][1] for i, b in enumerate(basis)),
        )
