"""The driver contract: every registered driver behaves the same at the interface.

Run over ``mujoco`` (simulator), ``can`` (python-can virtual bus against emulated MIT motors) and
``dynamixel`` (a pty against an emulated chain of 19 servos): lifecycle, clamp, round trip, and
faults that latch FAULTED with the joint named and torque off.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from hal.errors import HalError, LifecycleError, TargetError
from hal.registry import DRIVERS
from hal.types import DriverState
from tests.contract.rigs import DRIVER_NAMES, FAULTS, ROUND_TRIP_TOL

FAULT_CASES = [
    (name, fault, joint)
    for name in DRIVER_NAMES
    for fault, joint in zip(
        FAULTS[name], ("LF_knee", "RH_twist", "spine_2", "RH_knee"), strict=False
    )
]

drivers = pytest.mark.parametrize("name", DRIVER_NAMES)


def test_every_registered_driver_is_in_the_contract():
    assert set(DRIVERS) == set(DRIVER_NAMES)


@drivers
def test_open_connects_with_torque_off_and_reads_every_joint(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    state = rig.driver.read_state()
    assert rig.driver.state is DriverState.OPEN
    assert rig.torque_off()
    assert state.position.shape == state.velocity.shape == (19,)
    assert np.all(np.isfinite(state.position))


@drivers
def test_write_before_enable_is_refused(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    with pytest.raises(LifecycleError, match="enable"):
        rig.driver.write_targets(np.zeros(19))


@drivers
def test_enable_holds_the_measured_position(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    before = rig.driver.read_state().position
    rig.driver.enable()
    assert not rig.torque_off()
    held = rig.driver.last_target
    assert np.allclose(
        held,
        np.clip(before, rig.driver.clamp.lower, rig.driver.clamp.upper),
        atol=ROUND_TRIP_TOL[name],
    )


@drivers
def test_positions_reach_written_targets(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    rig.driver.enable()
    start = rig.driver.read_state().position
    lower, upper = rig.driver.clamp.lower, rig.driver.clamp.upper
    target = np.clip(start + np.where(start < 0.5 * (lower + upper), 0.1, -0.1), lower, upper)
    for _ in range(120):
        state = rig.tick(target)
    assert np.abs(state.position - target).max() < ROUND_TRIP_TOL[name]


@drivers
def test_targets_beyond_the_limits_are_clamped_before_the_bus(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    rig.driver.enable()
    upper = rig.driver.clamp.upper
    for _ in range(120):
        state = rig.tick(upper + 1.0)
    assert np.all(rig.driver.last_target <= upper)
    assert np.all(state.position <= upper + ROUND_TRIP_TOL[name])
    assert rig.driver.counters.position > 0


@drivers
def test_non_finite_target_is_refused_and_driver_stays_enabled(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    rig.driver.enable()
    bad = rig.driver.last_target
    bad[3] = np.nan
    with pytest.raises(TargetError, match=rig.driver.joint_names[3]):
        rig.driver.write_targets(bad)
    assert rig.driver.state is DriverState.ENABLED


@drivers
def test_disable_drops_torque_and_close_is_idempotent(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    rig.driver.enable()
    rig.driver.disable()
    assert rig.wait_torque_off()
    rig.driver.close()
    rig.driver.close()
    assert rig.driver.state is DriverState.CLOSED


@drivers
def test_close_while_enabled_drops_torque(make_rig, name):
    rig = make_rig(name)
    with rig.driver as driver:
        driver.enable()
    assert rig.driver.state is DriverState.CLOSED
    assert rig.wait_torque_off()


@pytest.mark.parametrize(
    ("name", "fault", "joint"), FAULT_CASES, ids=[f"{n}-{f}" for n, f, _ in FAULT_CASES]
)
def test_injected_fault_latches_faulted_naming_the_joint_with_torque_off(
    make_rig, name, fault, joint
):
    rig = make_rig(name)
    rig.driver.open()
    rig.driver.enable()
    hold = rig.driver.last_target
    rig.inject(fault, joint)
    raised = None
    try:
        rig.tick(hold)
    except HalError as exc:
        raised = exc
    assert rig.driver.state is DriverState.FAULTED
    assert joint in " ".join(rig.driver.faults)
    if raised is not None:
        assert joint in str(raised)
    assert rig.wait_torque_off()
    with pytest.raises(LifecycleError, match="faulted"):
        rig.driver.write_targets(hold)


@drivers
def test_driver_recovers_after_fault_by_close_and_open(make_rig, name):
    rig = make_rig(name)
    rig.driver.open()
    rig.driver.enable()
    rig.inject(FAULTS[name][0], "LF_yaw")
    with contextlib.suppress(HalError):
        rig.tick(rig.driver.last_target)
    assert rig.driver.state is DriverState.FAULTED
    rig.clear_faults()
    rig.driver.close()
    rig.driver.open()
    rig.driver.enable()
    rig.tick(rig.driver.last_target)
    assert rig.driver.state is DriverState.ENABLED
