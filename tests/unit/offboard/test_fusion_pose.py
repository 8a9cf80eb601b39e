"""Pose fusion: gating, dropout bridging, staleness, latency compensation, yaw unwrapping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.rotations import quat_from_axis_angle, wrap_angle
from offboard.fusion import FusionConfig, PoseFusion
from offboard.mocap.base import MocapSample
from typedconfig import ConfigError, load_section

DT = 0.01  # mocap period of the tests (s)


def sample(t, x=0.0, y=0.0, yaw=0.0, delay=0.0, tracked=True):
    """A sample captured at ``t`` on the source clock and received ``delay`` later."""
    pos = np.array([x, y, 0.05]) if tracked else np.full(3, np.nan)
    return MocapSample("salamander", t, t + delay, pos, quat_from_axis_angle("z", yaw), tracked)


def walk(fusion, n, vx=0.3, vy=0.0, wz=0.0, delay=0.0, t0=0.0):
    """Feed ``n`` samples of constant-velocity motion; return the last pose."""
    pose = None
    for k in range(n):
        t = t0 + k * DT
        pose = fusion.update(sample(t, vx * t, vy * t, wrap_angle(wz * t), delay), t + delay)
    return pose


def test_before_any_sample_the_pose_is_invalid_and_stale():
    pose = PoseFusion().predict(3.0)
    assert not pose.valid
    assert pose.stale


def test_config_rejects_out_of_range_values_naming_the_range():
    with pytest.raises(ConfigError, match=r"fusion.mocap_timeout: .*allowed \[0.001, 10.0\]"):
        load_section({"mocap_timeout": -1.0}, FusionConfig, "offboard.yaml", "fusion")


def test_velocity_converges_to_the_true_velocity():
    pose = walk(PoseFusion(), 30, vx=0.3, vy=-0.1, wz=0.5)
    assert pose.vx == pytest.approx(0.3)
    assert pose.vy == pytest.approx(-0.1)
    assert pose.yaw_rate == pytest.approx(0.5)


def test_yaw_rate_is_right_across_the_pi_wrap():
    f = PoseFusion()
    pose = walk(f, 40, vx=0.0, wz=2.0, t0=1.4)  # yaw crosses +pi at t ~ 1.57
    assert pose.yaw_rate == pytest.approx(2.0)
    assert pose.yaw_continuous > math.pi
    assert -math.pi <= pose.yaw < math.pi


def test_untracked_sample_is_a_counted_dropout():
    f = PoseFusion()
    walk(f, 5)
    assert f.update(sample(0.05, tracked=False), 0.05) is None
    assert f.counters.dropouts == 1


def test_jump_beyond_max_speed_is_rejected_and_counted():
    f = PoseFusion(FusionConfig(max_speed=1.0))
    walk(f, 5, vx=0.3)
    t = 5 * DT
    assert f.update(sample(t, x=0.3 * t + 0.5), t) is None
    assert f.counters.rejected_speed == 1
    assert f.predict(t).x == pytest.approx(0.3 * t, abs=1e-9)


def test_yaw_flip_beyond_max_yaw_rate_is_rejected():
    f = PoseFusion(FusionConfig(max_yaw_rate=6.0))
    walk(f, 5, vx=0.0)
    assert f.update(sample(0.05, yaw=math.pi), 0.05) is None
    assert f.counters.rejected_yaw == 1


def test_persistent_jump_restarts_the_track():
    f = PoseFusion(FusionConfig(max_consecutive_rejects=3))
    walk(f, 5, vx=0.0)
    poses = [f.update(sample(0.05 + k * DT, x=2.0), 0.05 + k * DT) for k in range(3)]
    assert poses[:2] == [None, None]
    assert poses[2].x == pytest.approx(2.0)
    assert f.counters.restarts == 1


def test_duplicate_and_out_of_order_samples_are_dropped():
    f = PoseFusion()
    walk(f, 5)
    assert f.update(sample(0.04, x=0.012), 0.05) is None
    assert f.update(sample(0.02, x=0.006), 0.05) is None
    assert f.counters.duplicates == 1
    assert f.counters.out_of_order == 1


def test_source_clock_restart_restarts_the_track():
    f = PoseFusion(FusionConfig(clock_reset_s=1.0))
    walk(f, 5, t0=100.0)
    pose = f.update(sample(0.0, x=30.0), 100.1)
    assert pose is not None and pose.x == pytest.approx(30.0)


def test_step_feeds_only_new_samples():
    f = PoseFusion()
    s = sample(0.0)
    for k in range(5):
        f.step(s, k * DT)
    assert f.counters.accepted == 1
    assert f.counters.duplicates == 0


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(1e-4, 0.5),  # time step
            finite,
            finite,
            st.floats(-10.0, 10.0),
            st.floats(0.0, 0.2),  # delay
            st.booleans(),
        ),
        min_size=1,
        max_size=40,
    ),
    st.floats(0.0, 2.0),
)
def test_output_is_finite_for_any_finite_input(steps, extra):
    f = PoseFusion()
    t = 0.0
    for dt, x, y, yaw, delay, tracked in steps:
        t += dt
        f.step(sample(t, x, y, yaw, delay, tracked), t + delay)
        pose = f.predict(t + delay + extra)
        if pose.valid:
            values = [pose.x, pose.y, pose.yaw, pose.vx, pose.vy, pose.yaw_rate, pose.age_s]
            assert all(math.isfinite(v) for v in values)
            assert -math.pi <= pose.yaw < math.pi


@settings(max_examples=200, deadline=None)
@given(
    max_speed=st.floats(0.1, 5.0),
    jump_factor=st.floats(1.5, 100.0),
    angle=st.floats(-math.pi, math.pi),
)
def test_gating_rejects_every_jump_faster_than_the_limit(max_speed, jump_factor, angle):
    cfg = FusionConfig(max_speed=max_speed, gate_margin_m=0.0)
    f = PoseFusion(cfg)
    f.update(sample(0.0), 0.0)
    dist = max_speed * DT * jump_factor
    assert f.update(sample(DT, dist * math.cos(angle), dist * math.sin(angle)), DT) is None
    assert f.counters.rejected_speed == 1


@settings(max_examples=200, deadline=None)
@given(
    max_speed=st.floats(0.1, 5.0),
    speed_factor=st.floats(0.0, 0.99),
    angle=st.floats(-math.pi, math.pi),
)
def test_gating_accepts_motion_within_the_limit(max_speed, speed_factor, angle):
    f = PoseFusion(FusionConfig(max_speed=max_speed, gate_margin_m=0.0))
    f.update(sample(0.0), 0.0)
    dist = max_speed * DT * speed_factor
    assert f.update(sample(DT, dist * math.cos(angle), dist * math.sin(angle)), DT) is not None


@settings(max_examples=100, deadline=None)
@given(
    vx=st.floats(-0.8, 0.8),
    vy=st.floats(-0.8, 0.8),
    gap=st.floats(0.0, 0.099),
)
def test_prediction_bridges_a_dropout_shorter_than_the_timeout(vx, vy, gap):
    f = PoseFusion(FusionConfig(mocap_timeout=0.1))
    walk(f, 10, vx=vx, vy=vy)
    t_last = 9 * DT
    pose = f.predict(t_last + gap)
    assert not pose.stale
    assert pose.x == pytest.approx(vx * (t_last + gap), abs=1e-9)
    assert pose.y == pytest.approx(vy * (t_last + gap), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(vx=st.floats(-0.8, 0.8), gap=st.floats(0.1001, 10.0))
def test_pose_is_stale_and_held_after_the_timeout(vx, gap):
    f = PoseFusion(FusionConfig(mocap_timeout=0.1))
    walk(f, 10, vx=vx)
    t_last = 9 * DT
    pose = f.predict(t_last + gap)
    assert pose.stale
    assert pose.age_s == pytest.approx(gap)
    assert pose.x == pytest.approx(vx * (t_last + 0.1), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    vx=st.floats(-0.8, 0.8),
    wz=st.floats(-2.0, 2.0),
    offset=st.floats(-1e3, 1e3),
    latency=st.floats(0.0, 0.05),
    jitter=st.lists(st.floats(0.0, 0.02), min_size=9, max_size=9),
    extra=st.floats(0.0, 0.05),
)
def test_latency_compensation_is_exact_on_constant_velocity(vx, wz, offset, latency, jitter, extra):
    # The source clock runs ``offset`` behind the local one; capture-to-receive takes ``latency``
    # (configured) plus a jitter >= 0 (the first sample has none). The fused pose at local time
    # ``now`` must be the true pose at source time ``now - offset``.
    # clock_drift=0: the drift allowance trades exactness for tracking a drifting clock.
    f = PoseFusion(FusionConfig(latency_s=latency, mocap_timeout=0.1, clock_drift=0.0))
    delays = [offset + latency + j for j in [0.0, *jitter]]
    for k, delay in enumerate(delays):
        t = k * DT
        f.update(sample(t, vx * t, 0.0, wrap_angle(wz * t), delay), t + delay)
    now = 9 * DT + delays[-1] + extra
    pose = f.predict(now)
    assert pose.x == pytest.approx(vx * (now - offset), abs=1e-6)
    assert pose.yaw_continuous == pytest.approx(wz * (now - offset), abs=1e-6)


def test_fixed_latency_mode_uses_receive_time_minus_latency():
    f = PoseFusion(FusionConfig(latency_mode="fixed", latency_s=0.02))
    walk(f, 10, vx=0.5, delay=7.0)  # source clock unrelated to the local one
    t_receive = 9 * DT + 7.0
    pose = f.predict(t_receive + 0.01)
    assert pose.x == pytest.approx(0.5 * (9 * DT + 0.03))


def test_clock_offset_estimate_follows_a_drifting_source_clock():
    # The source clock runs 50 ppm slow: the offset grows 50 µs/s, inside clock_drift (100 ppm).
    f = PoseFusion(FusionConfig(clock_drift=1e-4))
    for k in range(2000):
        t_local = k * DT
        f.update(sample(t_local * (1 - 5e-5), delay=t_local * 5e-5 + 0.004), t_local)
    assert f.clock_offset == pytest.approx(0.004 + 20 * 5e-5, abs=2e-5)
