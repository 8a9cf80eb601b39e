"""Leg inverse kinematics by damped least squares (paper eq. 8-10), batched over the 4 legs.

With 4 joints and a 3-D foot target J is 3x4, so eq. 10's (JᵀJ + λI)⁻¹Jᵀ is singular at λ = 0. We
use the identical-for-λ>0 form Jᵀ(JJᵀ + λI)⁻¹Δp, which at λ = 0 is the minimum-norm pseudo-inverse.
Damping is switched on only near a singularity (eq. 9: smallest singular value below a threshold),
and the redundant joint follows a posture term in the null space of J.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from onboard.locomotion.config import IKConfig
from onboard.locomotion.dls import dls_step
from onboard.locomotion.kinematics import LegKinematics


@dataclass(frozen=True)
class IKResult:
    """Leg joint angles (4, 4), residual foot error (4,) m, and per-leg flags."""

    q: np.ndarray
    error_m: np.ndarray
    unreachable: np.ndarray  # (4,) bool: target not reached within tolerance
    damped: np.ndarray  # (4,) bool: damping was active (near a singularity)


class LegIK:
    """Warm-started damped-least-squares IK for the four legs."""

    def __init__(self, kin: LegKinematics, cfg: IKConfig, posture: np.ndarray | None = None):
        self.kin = kin
        self.cfg = cfg
        self.posture = kin.home_legs() if posture is None else np.asarray(posture, float)
        self.lower = kin.lower + cfg.limit_margin_rad
        self.upper = kin.upper - cfg.limit_margin_rad
        self._lower_l = self.lower.tolist()
        self._upper_l = self.upper.tolist()
        self._posture_l = self.posture.tolist()

    def update(
        self, q: list[list[float]], target: list[list[float]]
    ) -> tuple[list[list[float]], list[float], list[bool]]:
        """One DLS update on plain lists: q (4x4 rad), foot targets (4x3 m) -> q, error, damped."""
        feet, cols = self.kin.forward_columns(q)
        cfg = self.cfg
        lo, hi, post = self._lower_l, self._upper_l, self._posture_l
        step_max = cfg.max_step_rad
        q_new, err, damped = [], [], []
        for k in range(4):
            qk = q[k]
            fx, fy, fz = feet[k]
            tx, ty, tz = target[k]
            dp = (tx - fx, ty - fy, tz - fz)
            perr = [post[k][j] - qk[j] for j in range(4)]
            dq, dmp = dls_step(
                cols[k], dp, perr, cfg.damping, cfg.singular_threshold, cfg.posture_gain
            )
            row = []
            lok, hik = lo[k], hi[k]
            for j in range(4):
                d = dq[j]
                d = -step_max if d < -step_max else (step_max if d > step_max else d)
                v = qk[j] + d
                row.append(lok[j] if v < lok[j] else (hik[j] if v > hik[j] else v))
            q_new.append(row)
            err.append(math.sqrt(dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2]))
            damped.append(dmp)
        return q_new, err, damped

    def step(self, q: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One DLS update from ``q`` (4, 4) toward foot ``target`` (4, 3); returns q, error, damped."""
        q_new, err, damped = self.update(np.asarray(q).tolist(), np.asarray(target).tolist())
        return np.array(q_new), np.array(err), np.array(damped)

    def solve(self, q0: np.ndarray, target: np.ndarray, iterations: int | None = None) -> IKResult:
        """Iterate from ``q0`` until the foot error is within tolerance or iterations run out.

        The reported error is the one measured before the last update (an upper bound when the
        update converges), which saves a forward pass per tick.
        """
        q = np.asarray(q0, float).tolist()
        tgt = np.asarray(target, float).tolist()
        n = self.cfg.iterations if iterations is None else iterations
        damped_any = [False] * 4
        err = [0.0] * 4
        for _ in range(n):
            q, err, damped = self.update(q, tgt)
            damped_any = [a or b for a, b in zip(damped_any, damped, strict=True)]
            if max(err) < self.cfg.tolerance_m:
                break
        e = np.array(err)
        return IKResult(np.array(q), e, e > max(self.cfg.tolerance_m, 1e-3), np.array(damped_any))

    def foot_error(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Distance (4,) m between the feet at ``q`` and ``target``."""
        feet, _ = self.kin.forward(q, jacobian=False)
        return np.linalg.norm(target - feet, axis=1)
