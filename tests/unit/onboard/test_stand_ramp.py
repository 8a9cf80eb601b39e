"""Soft start: from any pose at enable to the stand pose, no tick faster than the rate limit."""

from __future__ import annotations

import dataclasses
import uuid

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hal.clamp import JointClamp
from hal.robot import load_robot
from onboard.stand_ramp import StandRamp, smoothstep

ROBOT = load_robot("salamander")
N = len(ROBOT.joint_names)
PERIOD = 0.005
STEP = ROBOT.max_speed * PERIOD


def poses(margin: float) -> st.SearchStrategy[np.ndarray]:
    """Joint vectors up to ``margin`` rad outside the limits."""
    return st.tuples(
        *(
            st.floats(lo - margin, hi + margin, allow_nan=False)
            for lo, hi in zip(ROBOT.lower, ROBOT.upper, strict=True)
        )
    ).map(np.array)


def ramp_targets(ramp: StandRamp, stand: np.ndarray, ticks: int) -> list[np.ndarray]:
    return [ramp.blend(k * PERIOD, stand) for k in range(1, ticks + 1)]


def test_smoothstep_starts_and_ends_flat():
    assert smoothstep(0.0) == 0.0 and smoothstep(1.0) == 1.0
    assert smoothstep(1e-4) < 1e-11 and 1.0 - smoothstep(1.0 - 1e-4) < 1e-11
    assert smoothstep(-3.0) == 0.0 and smoothstep(7.0) == 1.0


@settings(max_examples=300, deadline=None)
@given(start=poses(3.0), stand=poses(0.0), seconds=st.floats(0.0, 3.0))
def test_from_any_start_pose_no_tick_moves_a_joint_faster_than_its_rate_limit(
    start, stand, seconds
):
    clamp = JointClamp(ROBOT.joint_names, ROBOT.lower, ROBOT.upper, ROBOT.max_speed)
    ramp = StandRamp(seconds, ROBOT.max_speed)
    ramp.restart(start)
    previous = last_blend = start
    for k in range(1, 2000):
        target = ramp.blend(k * PERIOD, stand)
        # The blend alone already respects the rate limit; the HAL clamp holds underneath.
        assert np.all(np.abs(target - last_blend) <= STEP * (1 + 1e-9) + 1e-12)
        sent = clamp.apply(target, previous, PERIOD).targets
        assert np.all(np.abs(sent - previous) <= STEP + 1e-12)
        previous, last_blend = sent, target
        if ramp.done() and np.array_equal(sent, stand):
            break
    np.testing.assert_allclose(previous, stand, atol=1e-12)


def test_the_blend_takes_the_configured_time_when_the_rate_limit_allows(robot):
    ramp = StandRamp(2.0, robot.max_speed)
    start = np.clip(np.zeros(N) + 0.1, robot.lower, robot.upper)
    ramp.restart(start)
    stand = start + 0.05
    targets = ramp_targets(ramp, stand, 402)
    assert ramp.duration == 2.0
    assert np.all(targets[399] < stand)  # t = 2.0 s - 5 ms after the first blend
    np.testing.assert_array_equal(targets[400], stand)


def test_a_long_way_stretches_the_blend_to_the_rate_limit(robot):
    ramp = StandRamp(0.1, robot.max_speed)
    ramp.restart(np.zeros(N))
    stand = np.zeros(N)
    stand[robot.index("LF_knee")] = 2.0
    ramp.blend(0.0, stand)
    assert ramp.duration == pytest.approx(15 / 8 * 2.0 / 7.5)


def test_zero_seconds_means_as_fast_as_the_rate_limits_allow(robot):
    ramp = StandRamp(0.0, robot.max_speed)
    ramp.restart(np.zeros(N))
    stand = np.full(N, 0.3)
    ramp.blend(0.0, stand)
    assert ramp.duration == pytest.approx(15 / 8 * 0.3 / 7.5)


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(start=poses(0.4))
def test_on_the_can_driver_enable_and_soft_start_never_jump(start):
    """Real driver on emulated MIT motors (virtual bus): start anywhere, even outside limits."""
    from hal.drivers.can import CanDriver, load_can_config
    from hal.emulators.can_motor import emulate_driver_buses

    cfg = dataclasses.replace(load_can_config(ROBOT), interface="virtual", reply_timeout=0.05)
    tag = uuid.uuid4().hex[:8]
    driver = CanDriver(
        ROBOT, config=cfg, channel_map={c: f"soft-{tag}-{c}" for c in ("can0", "can1")}
    )
    buses = emulate_driver_buses(driver, initial=dict(zip(ROBOT.joint_names, start, strict=True)))
    for bus in buses.values():
        bus.start()
    try:
        driver.open()
        driver.enable()
        measured = driver.read_state().position
        # Enable holds the measured position, not the nearest limit.
        np.testing.assert_allclose(driver.last_target, measured)
        np.testing.assert_allclose(measured, start, atol=1e-3)
        stand = 0.5 * (ROBOT.lower + ROBOT.upper)
        ramp = StandRamp(0.05, ROBOT.max_speed)
        ramp.restart(measured)
        previous = driver.last_target
        k = 0
        while not ramp.done():
            k += 1
            sent = driver.write_targets(ramp.blend(k * PERIOD, stand))
            assert np.all(np.abs(sent - previous) <= STEP + 1e-12)
            previous = sent
        np.testing.assert_allclose(previous, stand)
    finally:
        driver.close()
        for bus in buses.values():
            bus.stop()


def test_knees_resting_below_their_limit_rise_at_the_rate_limit_on_the_can_driver(robot):
    from hal.drivers.can import CanDriver, load_can_config
    from hal.emulators.can_motor import emulate_driver_buses

    cfg = dataclasses.replace(load_can_config(robot), interface="virtual", reply_timeout=0.05)
    tag = uuid.uuid4().hex[:8]
    driver = CanDriver(
        robot, config=cfg, channel_map={c: f"knee-{tag}-{c}" for c in ("can0", "can1")}
    )
    knees = [n for n in robot.joint_names if n.endswith("knee")]
    buses = emulate_driver_buses(driver, initial=dict.fromkeys(knees, -0.25))
    for bus in buses.values():
        bus.start()
    try:
        driver.open()
        driver.enable()
        sent = driver.write_targets(np.clip(driver.last_target, robot.lower, robot.upper))
        for name in knees:
            assert sent[robot.index(name)] == pytest.approx(-0.25 + 7.5 * PERIOD, abs=1e-3)
    finally:
        driver.close()
        for bus in buses.values():
            bus.stop()
