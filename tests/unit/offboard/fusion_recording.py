"""Recorded pose fusion: fixed-seed mocap streams through PoseFusion and the file they were stored in.

The streams mix what a real source sends: steady walking with noise and yaw across ±pi,
outliers, dropouts, duplicates, out-of-order and non-finite samples, a source clock restart,
silences past the timeout and quaternions of any norm. ``python -m tests.unit.offboard.fusion_recording``
rewrites the recording from the code as it is; the test compares the code against the stored
one, so run it only when a change of the fused poses is intended.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from offboard.fusion import FusionConfig, PoseFusion
from offboard.mocap.base import MocapSample

RECORDING = Path(__file__).resolve().parent / "data" / "fusion_poses.npz"

#: name -> (seed, calls, fusion settings)
SCENARIOS = {
    "measured": (0, 1600, FusionConfig()),
    "fixed": (1, 1000, FusionConfig(latency_mode="fixed", latency_s=0.01)),
    "strict": (2, 1000, FusionConfig(max_consecutive_rejects=2, velocity_alpha=1.0)),
}
POSE_FIELDS = ("x", "y", "yaw", "vx", "vy", "yaw_rate", "age_s", "stale", "yaw_continuous")
COUNTERS = ("accepted", "rejected_speed", "rejected_yaw", "dropouts", "duplicates")
COUNTERS += ("out_of_order", "restarts")


def _quat(yaw: float, rng: np.random.Generator) -> np.ndarray:
    q = np.array((math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)))
    r = rng.random()
    if r < 0.02:
        q = q * rng.uniform(0.1, 3.0)  # not normalized
    elif r < 0.025:
        q = np.zeros(4)
    elif r < 0.03:
        q = q * 1e-8  # too short to have a direction
    elif r < 0.035:
        q = q * 1e200  # its norm overflows
    return q


def stream(seed: int, calls: int):
    """``(now, sample or None)`` per call: a walking robot seen by an imperfect source."""
    rng = np.random.default_rng(seed)
    t_src, now, x, y, yaw = 5.0, 0.0, 0.0, 0.0, 3.0
    last = None
    for k in range(calls):
        now += 0.01
        r = rng.random()
        if 1000 <= k < 1010:
            yield now, None  # a silence past the timeout
            continue
        if k == 1500:
            t_src = 0.5  # the source clock restarted
        t_src += 0.01 * rng.uniform(0.9, 1.1)
        x += 0.003 + rng.normal(0.0, 0.0005)
        y += 0.001 * math.sin(0.01 * k)
        yaw += 0.02
        delay = 0.004 + abs(rng.normal(0.0, 0.002))
        pos = np.array((x + rng.normal(0.0, 0.001), y, 0.05))
        q = _quat(yaw + rng.normal(0.0, 0.005), rng)
        tracked = True
        if r < 0.04:
            pos = pos + rng.normal(0.0, 0.3, 3)  # an outlier
        elif r < 0.07:
            yield now, last  # nothing new: the same sample again
            continue
        elif r < 0.10:
            pos, q, tracked = np.full(3, np.nan), np.full(4, np.nan), False
        elif r < 0.11 and last is not None:
            s = MocapSample("b", last.t_capture - 0.02, now, pos, q)  # out of order
            yield now, s
            continue
        elif r < 0.115:
            pos = np.array((math.inf, y, 0.05))
        elif r < 0.12:
            yield now, MocapSample("b", math.nan, now, pos, q)
            continue
        elif r < 0.125 and last is not None:
            yield now, MocapSample("b", last.t_capture, now, pos, q)  # a duplicate capture
            continue
        elif 1200 <= k < 1215:
            pos = pos + np.array((0.5, 0.0, 0.0))  # the body was moved
        last = MocapSample("b", t_src, t_src + delay + (0.0 if k < 1500 else 7.0), pos, q, tracked)
        yield now, last


def record(scenario: str) -> dict[str, np.ndarray]:
    """Per call of ``scenario``: the fused pose, its validity, the counters, the measured
    position and the clock offset (NaN where None)."""
    seed, calls, cfg = SCENARIOS[scenario]
    fusion = PoseFusion(cfg)
    rows, valid, counts, extra = [], [], [], []
    for now, sample in stream(seed, calls):
        pose = fusion.step(sample, now)
        rows.append([float(getattr(pose, f)) for f in POSE_FIELDS])
        valid.append(pose.valid)
        c = fusion.counters
        counts.append([getattr(c, f) for f in COUNTERS])
        xy = fusion.measured_xy
        off = fusion.clock_offset
        extra.append(
            [*(xy if xy is not None else (math.nan, math.nan)), math.nan if off is None else off]
        )
    return {
        "pose": np.array(rows),
        "valid": np.array(valid),
        "counters": np.array(counts),
        "measured_offset": np.array(extra),
    }


def record_all() -> dict[str, np.ndarray]:
    """Every scenario, keyed ``scenario/field``."""
    return {f"{s}/{k}": v for s in SCENARIOS for k, v in record(s).items()}


if __name__ == "__main__":
    RECORDING.parent.mkdir(exist_ok=True)
    np.savez_compressed(RECORDING, **record_all())
    print(f"wrote {RECORDING}")
