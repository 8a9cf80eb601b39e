"""Pose fusion: mocap samples in, a planar trunk pose at the caller's time out (pure; time is input).

What it does to the stream of :class:`~offboard.mocap.base.MocapSample`:

* **gating** — a sample implying a speed above ``max_speed`` (m/s) or a yaw rate above
  ``max_yaw_rate`` (rad/s) since the last accepted one (plus a noise margin) is rejected and
  counted; after ``max_consecutive_rejects`` in a row the filter restarts on the new position (the
  robot was really moved, or the first sample was the outlier);
* **latency compensation** — each sample's capture instant is mapped to the local clock
  (``latency_mode: measured``: capture time + the smallest seen ``t_receive - t_capture``, which
  absorbs the clock offset and the transport delay, minus ``latency_s``; ``fixed``: receive time
  minus ``latency_s``) and the pose is predicted forward from there to ``now``;
* **dropout bridging** — between samples and through dropouts the pose is predicted at constant
  velocity (alpha-filtered finite differences) until ``mocap_timeout`` after the last accepted
  sample was received; past that the pose is held and flagged ``stale``;
* **yaw unwrapping** — yaw is tracked continuously so the yaw rate is right across ±pi.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hal.rotations import wrap_angle, yaw_from_quat
from offboard.mocap.base import MocapSample, finite_pose
from typedconfig import bounded, choice


@dataclass(frozen=True)
class FusionConfig:
    """Gating, bridging and latency settings of :class:`PoseFusion` (SI units)."""

    mocap_timeout: float = bounded(0.1, 0.001, 10.0)
    max_speed: float = bounded(1.0, 0.01, 50.0)
    max_yaw_rate: float = bounded(6.0, 0.01, 200.0)
    gate_margin_m: float = bounded(0.02, 0.0, 1.0)
    gate_margin_rad: float = bounded(0.1, 0.0, 3.2)
    max_consecutive_rejects: int = bounded(10, 1, 100_000)
    velocity_alpha: float = bounded(0.3, 0.01, 1.0)
    latency_mode: str = choice("measured", ("measured", "fixed"))
    latency_s: float = bounded(0.0, 0.0, 1.0)
    clock_drift: float = bounded(1e-4, 0.0, 0.01)
    clock_reset_s: float = bounded(1.0, 0.001, 1000.0)


@dataclass(frozen=True)
class FusedPose:
    """Planar trunk pose at local time ``t``: m, rad, m/s, rad/s; ``age_s`` since the last good sample.

    ``valid`` is False until a first sample is accepted; ``stale`` is True then and whenever the
    last accepted sample was received more than ``mocap_timeout`` before ``t``.
    """

    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    yaw_rate: float
    age_s: float
    stale: bool
    t: float
    yaw_continuous: float = 0.0
    valid: bool = True


@dataclass
class FusionCounters:
    """Samples accepted and dropped, by reason."""

    accepted: int = 0
    rejected_speed: int = 0
    rejected_yaw: int = 0
    dropouts: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    restarts: int = 0


@dataclass(frozen=True)
class _Anchor:
    x: float
    y: float
    yaw_raw: float
    yaw: float  # unwrapped
    t_capture: float  # source clock
    t_local: float  # estimated capture instant on the local clock
    t_receive: float


class PoseFusion:
    """Turns mocap samples into a gated, latency-compensated, bridged planar pose."""

    def __init__(self, config: FusionConfig | None = None) -> None:
        self.config = config or FusionConfig()
        self._counters = FusionCounters()
        self.reset()

    def reset(self) -> None:
        """Forget the track (the counters are kept)."""
        self._anchor: _Anchor | None = None
        self._v = np.zeros(3)  # vx, vy, yaw rate
        self._have_v = False
        self._offset: float | None = None
        self._rejects_in_row = 0
        self._last_seen: tuple[float, float] | None = None

    @property
    def counters(self) -> FusionCounters:
        """A snapshot of the counters."""
        return dataclasses.replace(self._counters)

    @property
    def measured_xy(self) -> tuple[float, float] | None:
        """Position (m) of the last accepted sample, as measured (no prediction); None before."""
        a = self._anchor
        return None if a is None else (a.x, a.y)

    @property
    def clock_offset(self) -> float | None:
        """Current estimate of min(t_receive - t_capture) (s), or None before any sample."""
        return self._offset

    def step(self, sample: MocapSample | None, now: float) -> FusedPose:
        """For a loop tick: feed ``sample`` if it is new since the last call, return the pose at ``now``."""
        if sample is not None and (sample.t_capture, sample.t_receive) != self._last_seen:
            self._last_seen = (sample.t_capture, sample.t_receive)
            self.update(sample, now)
        return self.predict(now)

    def update(self, sample: MocapSample, now: float) -> FusedPose | None:
        """Feed one sample; the pose at ``now`` if it was accepted, None if it was dropped."""
        cfg = self.config
        c = self._counters
        times_ok = math.isfinite(sample.t_capture) and math.isfinite(sample.t_receive)
        if not (sample.tracked and times_ok and finite_pose(sample.position, sample.quaternion)):
            c.dropouts += 1
            return None
        x, y = float(sample.position[0]), float(sample.position[1])
        yaw_raw = yaw_from_quat(sample.quaternion)
        a = self._anchor
        if a is not None:
            if sample.t_capture == a.t_capture:
                c.duplicates += 1
                return None
            if sample.t_capture < a.t_capture:
                if a.t_capture - sample.t_capture <= cfg.clock_reset_s:
                    c.out_of_order += 1
                    return None
                self._restart()  # the source clock restarted (e.g. a new QTM measurement)
                a = None
        t_local = self._local_capture_time(sample, a)
        if a is not None:
            dt = sample.t_capture - a.t_capture
            dist = math.hypot(x - a.x, y - a.y)
            dyaw = abs(wrap_angle(yaw_raw - a.yaw_raw))
            reason = None
            if dist > cfg.max_speed * dt + cfg.gate_margin_m:
                reason = "rejected_speed"
            elif dyaw > cfg.max_yaw_rate * dt + cfg.gate_margin_rad:
                reason = "rejected_yaw"
            if reason is not None:
                setattr(c, reason, getattr(c, reason) + 1)
                self._rejects_in_row += 1
                if self._rejects_in_row < cfg.max_consecutive_rejects:
                    return None
                self._restart()
                a = None
        if a is None:
            yaw = yaw_raw
        else:
            yaw = a.yaw + wrap_angle(yaw_raw - a.yaw_raw)
            dt = sample.t_capture - a.t_capture
            measured = np.array([(x - a.x) / dt, (y - a.y) / dt, (yaw - a.yaw) / dt])
            if self._have_v:
                self._v = self._v + cfg.velocity_alpha * (measured - self._v)
            else:
                self._v, self._have_v = measured, True
        self._anchor = _Anchor(x, y, yaw_raw, yaw, sample.t_capture, t_local, sample.t_receive)
        self._rejects_in_row = 0
        c.accepted += 1
        return self.predict(now)

    def predict(self, now: float) -> FusedPose:
        """The pose at local time ``now``, predicted at constant velocity (held once stale)."""
        a = self._anchor
        if a is None:
            return FusedPose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf, True, now, 0.0, valid=False)
        cfg = self.config
        age = now - a.t_receive
        # Extrapolate no further than mocap_timeout past the last receipt: after that, hold.
        horizon = min(max(0.0, now - a.t_local), (a.t_receive - a.t_local) + cfg.mocap_timeout)
        vx, vy, wz = (float(v) for v in self._v)
        yaw = a.yaw + wz * horizon
        return FusedPose(
            x=a.x + vx * horizon,
            y=a.y + vy * horizon,
            yaw=wrap_angle(yaw),
            vx=vx,
            vy=vy,
            yaw_rate=wz,
            age_s=age,
            stale=age > cfg.mocap_timeout,
            t=now,
            yaw_continuous=yaw,
        )

    # ----------------------------------------------------------------------------------------
    def _restart(self) -> None:
        self._counters.restarts += 1
        self._anchor = None
        self._v = np.zeros(3)
        self._have_v = False
        self._offset = None
        self._rejects_in_row = 0

    def _local_capture_time(self, sample: MocapSample, a: _Anchor | None) -> float:
        cfg = self.config
        if cfg.latency_mode == "fixed":
            return sample.t_receive - cfg.latency_s
        d = sample.t_receive - sample.t_capture
        if self._offset is None or a is None:
            off = d
        else:
            # Leaky minimum: the fastest delivery seen, allowed to creep up with clock drift.
            leak = cfg.clock_drift * max(0.0, sample.t_receive - a.t_receive)
            off = min(d, self._offset + leak)
        self._offset = off
        return sample.t_capture + off - cfg.latency_s
