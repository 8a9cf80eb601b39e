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
from typing import Any

from hal.rotations import wrap_angle
from offboard.mocap.base import MocapSample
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


# The last accepted sample: x, y, raw and unwrapped yaw, capture time on the source clock, the
# estimated capture instant on the local clock, receive time. A tuple: built once per sample.
_X, _Y, _YAW_RAW, _YAW, _T_CAPTURE, _T_LOCAL, _T_RECEIVE = range(7)


def _floats(values: Any) -> list[float]:
    """The entries of an array or sequence as Python floats."""
    tolist = getattr(values, "tolist", None)
    return tolist() if tolist is not None else [float(v) for v in values]


def _finite_pose(position: list[float], quaternion: list[float]) -> bool:
    """:func:`offboard.mocap.base.finite_pose` on floats: every coordinate finite and the
    quaternion's norm finite and above 1e-6."""
    isfinite = math.isfinite
    for v in position:
        if not isfinite(v):
            return False
    sq = 0.0
    for v in quaternion:
        if not isfinite(v):
            return False
        sq += v * v
    norm = math.sqrt(sq)
    return isfinite(norm) and norm > 1e-6


class PoseFusion:
    """Turns mocap samples into a gated, latency-compensated, bridged planar pose."""

    def __init__(self, config: FusionConfig | None = None) -> None:
        self.config = config or FusionConfig()
        self._counters = FusionCounters()
        self.reset()

    def reset(self) -> None:
        """Forget the track (the counters are kept)."""
        self._anchor: tuple[float, ...] | None = None
        self._v = (0.0, 0.0, 0.0)  # vx, vy, yaw rate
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
        return None if a is None else (a[_X], a[_Y])

    @property
    def clock_offset(self) -> float | None:
        """Current estimate of min(t_receive - t_capture) (s), or None before any sample."""
        return self._offset

    def step(self, sample: MocapSample | None, now: float) -> FusedPose:
        """For a loop tick: feed ``sample`` if it is new since the last call, return the pose at ``now``."""
        if sample is not None:
            seen = (sample.t_capture, sample.t_receive)
            if seen != self._last_seen:
                self._last_seen = seen
                self._accept(sample)
        return self.predict(now)

    def update(self, sample: MocapSample, now: float) -> FusedPose | None:
        """Feed one sample; the pose at ``now`` if it was accepted, None if it was dropped."""
        return self.predict(now) if self._accept(sample) else None

    def _accept(self, sample: MocapSample) -> bool:
        """Gate ``sample`` and, if it passes, make it the anchor; whether it was accepted."""
        cfg = self.config
        c = self._counters
        t_capture, t_receive = sample.t_capture, sample.t_receive
        times_ok = math.isfinite(t_capture) and math.isfinite(t_receive)
        if not (sample.tracked and times_ok):
            c.dropouts += 1
            return False
        position = _floats(sample.position)
        quaternion = _floats(sample.quaternion)
        if not _finite_pose(position, quaternion):
            c.dropouts += 1
            return False
        x, y = position[0], position[1]
        w, qx, qy, qz = quaternion
        yaw_raw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        a = self._anchor
        if a is not None:
            if t_capture == a[_T_CAPTURE]:
                c.duplicates += 1
                return False
            if t_capture < a[_T_CAPTURE]:
                if a[_T_CAPTURE] - t_capture <= cfg.clock_reset_s:
                    c.out_of_order += 1
                    return False
                self._restart()  # the source clock restarted (e.g. a new QTM measurement)
                a = None
        t_local = self._local_capture_time(t_capture, t_receive, a)
        if a is not None:
            dt = t_capture - a[_T_CAPTURE]
            dist = math.hypot(x - a[_X], y - a[_Y])
            dyaw = abs(wrap_angle(yaw_raw - a[_YAW_RAW]))
            rejected = True
            if dist > cfg.max_speed * dt + cfg.gate_margin_m:
                c.rejected_speed += 1
            elif dyaw > cfg.max_yaw_rate * dt + cfg.gate_margin_rad:
                c.rejected_yaw += 1
            else:
                rejected = False
            if rejected:
                self._rejects_in_row += 1
                if self._rejects_in_row < cfg.max_consecutive_rejects:
                    return False
                self._restart()
                a = None
        if a is None:
            yaw = yaw_raw
        else:
            yaw = a[_YAW] + wrap_angle(yaw_raw - a[_YAW_RAW])
            dt = t_capture - a[_T_CAPTURE]
            mx, my, mw = (x - a[_X]) / dt, (y - a[_Y]) / dt, (yaw - a[_YAW]) / dt
            if self._have_v:
                alpha = cfg.velocity_alpha
                vx, vy, vw = self._v
                self._v = (vx + alpha * (mx - vx), vy + alpha * (my - vy), vw + alpha * (mw - vw))
            else:
                self._v, self._have_v = (mx, my, mw), True
        self._anchor = (x, y, yaw_raw, yaw, t_capture, t_local, t_receive)
        self._rejects_in_row = 0
        c.accepted += 1
        return True

    def predict(self, now: float) -> FusedPose:
        """The pose at local time ``now``, predicted at constant velocity (held once stale)."""
        a = self._anchor
        if a is None:
            return FusedPose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf, True, now, 0.0, valid=False)
        timeout = self.config.mocap_timeout
        t_local, t_receive = a[_T_LOCAL], a[_T_RECEIVE]
        age = now - t_receive
        # Extrapolate no further than mocap_timeout past the last receipt: after that, hold.
        horizon = min(max(0.0, now - t_local), (t_receive - t_local) + timeout)
        vx, vy, wz = self._v
        yaw = a[_YAW] + wz * horizon
        return FusedPose(
            a[_X] + vx * horizon,
            a[_Y] + vy * horizon,
            (yaw + math.pi) % (2.0 * math.pi) - math.pi,  # wrap_angle, inlined on this path
            vx,
            vy,
            wz,
            age,
            age > timeout,
            now,
            yaw,
        )

    # ----------------------------------------------------------------------------------------
    def _restart(self) -> None:
        self._counters.restarts += 1
        self._anchor = None
        self._v = (0.0, 0.0, 0.0)
        self._have_v = False
        self._offset = None
        self._rejects_in_row = 0

    def _local_capture_time(
        self, t_capture: float, t_receive: float, a: tuple[float, ...] | None
    ) -> float:
        cfg = self.config
        if cfg.latency_mode == "fixed":
            return t_receive - cfg.latency_s
        d = t_receive - t_capture
        if self._offset is None or a is None:
            off = d
        else:
            # Leaky minimum: the fastest delivery seen, allowed to creep up with clock drift.
            leak = cfg.clock_drift * max(0.0, t_receive - a[_T_RECEIVE])
            off = min(d, self._offset + leak)
        self._offset = off
        return t_capture + off - cfg.latency_s
