"""``MujocoDriver.write_sequence``: a lockstep run of targets in one call equals the writes one by one."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from hal.drivers import mujoco_kernel
from hal.drivers.mujoco import MujocoDriver
from hal.errors import DriverIOError, LifecycleError, TargetError
from hal.robot import RobotDescription
from hal.types import DriverState

PERIOD = 0.005
TICKS = 60


def make(robot: RobotDescription, **kwargs) -> MujocoDriver:
    d = MujocoDriver(robot, period=PERIOD, **kwargs)
    d.open()
    d.enable()
    return d


def wobble(d: MujocoDriver, ticks: int = TICKS) -> np.ndarray:
    """Targets around home, some beyond the joint limits and the rate limit (clamped)."""
    rng = np.random.default_rng(4)
    home = d.robot.home_qpos(d.model)
    return home + rng.normal(0.0, 0.6, (ticks, len(home)))


def one_by_one(d: MujocoDriver, targets: np.ndarray, read: np.ndarray):
    sent, xpos, xmat = [], np.zeros((len(targets), 3)), np.zeros((len(targets), 9))
    core = d.sim
    for i, t in enumerate(targets):
        sent.append(d.write_targets(t))
        if read[i]:
            core.trunk_pose()
            xpos[i] = core.data.site_xpos[core.trunk_site]
            xmat[i] = core.data.site_xmat[core.trunk_site]
    return np.array(sent), xpos, xmat


def in_one_call(d: MujocoDriver, targets: np.ndarray, read: np.ndarray):
    xpos, xmat = np.zeros((len(targets), 3)), np.zeros((len(targets), 9))
    sent = d.write_sequence(targets, read, xpos, xmat)
    return sent, xpos, xmat


SETUPS = {
    "calibrated, no latency": {},
    "latency of several periods": {"latency": 0.0125},
    "latency longer than the delay line's first ring": {"latency": 0.2},
    "miscalibrated servos": {
        "latency": 0.004,
        "joint_offsets": {"spine_1": 0.05},
        "joint_directions": {"spine_2": -1},
    },
}


@pytest.fixture
def pair(robot: RobotDescription, request) -> Iterator[tuple[MujocoDriver, MujocoDriver]]:
    kwargs = SETUPS[request.param]
    a, b = make(robot, **kwargs), make(robot, **kwargs)
    yield a, b
    a.close()
    b.close()


@pytest.mark.parametrize("pair", sorted(SETUPS), indirect=True)
def test_a_sequence_sends_clamps_and_steps_as_the_writes_one_by_one(pair) -> None:
    a, b = pair
    targets = wobble(a)
    read = np.arange(TICKS) % 3 == 0
    want = one_by_one(a, targets, read)
    got = in_one_call(b, targets, read)
    for w, g in zip(want, got, strict=True):
        np.testing.assert_array_equal(g, w)
    np.testing.assert_array_equal(b.data.qpos, a.data.qpos)
    np.testing.assert_array_equal(b.data.qvel, a.data.qvel)
    np.testing.assert_array_equal(b.last_target, a.last_target)
    assert b.counters == a.counters
    assert b.counters.rate > 0 and b.counters.position > 0
    assert b.sim_time == a.sim_time


@pytest.mark.skipif(not mujoco_kernel.AVAILABLE, reason="the compiled periods need numba")
@pytest.mark.parametrize("pair", ["latency of several periods"], indirect=True)
def test_the_python_fallback_of_a_sequence_equals_the_compiled_periods(pair, monkeypatch) -> None:
    a, b = pair
    targets, read = wobble(a), np.ones(TICKS, dtype=bool)
    with monkeypatch.context() as m:
        m.setattr(mujoco_kernel, "AVAILABLE", False)
        want = in_one_call(a, targets, read)
    got = in_one_call(b, targets, read)
    for w, g in zip(want, got, strict=True):
        np.testing.assert_array_equal(g, w)
    np.testing.assert_array_equal(b.data.qpos, a.data.qpos)
    assert b.counters == a.counters


def refused_at_row_6(robot: RobotDescription, read: np.ndarray):
    """Ten rows whose seventh is not finite, one by one up to it (a) and in one call (b):
    the drivers, the refusal, and each run's trunk poses (read where ``read`` is set)."""
    a, b = make(robot), make(robot)
    targets = wobble(a, 10)
    targets[6, 3] = np.nan
    want = one_by_one(a, targets[:6], read[:6])
    xpos, xmat = np.zeros((10, 3)), np.zeros((10, 9))
    with pytest.raises(TargetError) as refused:
        b.write_sequence(targets, read, xpos, xmat)
    return a, b, refused.value, want[1:], (xpos, xmat)


def test_a_non_finite_row_is_refused_after_the_rows_before_it_ran(robot) -> None:
    a, b, refused, _, _ = refused_at_row_6(robot, np.zeros(10, dtype=bool))
    try:
        assert a.joint_names[3] in str(refused)
        np.testing.assert_array_equal(b.data.qpos, a.data.qpos)
        assert b.sim_time == pytest.approx(6 * PERIOD)
        assert b.state is DriverState.ENABLED
    finally:
        a.close()
        b.close()


def test_the_trunk_pose_read_before_a_refused_row_is_the_one_that_row_ended_in(robot) -> None:
    # The compiled run reads a row's pose from the next physics step, and from mj_kinematics
    # when no step follows: at the end, and before a refused row.
    a, b, _, (want_xpos, want_xmat), (xpos, xmat) = refused_at_row_6(robot, np.ones(10, bool))
    try:
        np.testing.assert_array_equal(xpos[:6], want_xpos)
        np.testing.assert_array_equal(xmat[:6], want_xmat)
    finally:
        a.close()
        b.close()


def test_a_diverging_sequence_faults_the_driver_naming_the_bad_state(robot) -> None:
    d = make(robot)
    try:
        with d.locked():
            d.data.qvel[:] = 1e12
        with pytest.raises(DriverIOError, match="diverged"):
            in_one_call(d, wobble(d, 5), np.zeros(5, dtype=bool))
        assert d.state is DriverState.FAULTED
    finally:
        d.close()


def test_a_sequence_needs_lockstep_mode_and_torque(robot) -> None:
    d = MujocoDriver(robot, period=PERIOD)
    d.open()
    try:
        with pytest.raises(LifecycleError, match="enable"):
            in_one_call(d, wobble(d, 2), np.zeros(2, dtype=bool))
    finally:
        d.close()
    rt = MujocoDriver(robot, period=PERIOD, mode="realtime")
    with pytest.raises(LifecycleError, match="lockstep"):
        rt.write_sequence(np.zeros((1, 19)), np.zeros(1, bool), np.zeros((1, 3)), np.zeros((1, 9)))
