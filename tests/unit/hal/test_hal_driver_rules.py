"""The Driver base class owns the rules: validation, clamping and the lifecycle, for every backend."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.driver import Driver
from hal.errors import DriverIOError, LifecycleError, TargetError
from hal.robot import RobotDescription
from hal.types import DriverState, JointState

PERIOD = 0.01


class RecordingDriver(Driver):
    """A backend that records what reaches it; its joints sit at ``start`` (default mid-range)."""

    name = "recording"

    def __init__(self, robot: RobotDescription, start: np.ndarray | None = None) -> None:
        super().__init__(robot, period=PERIOD)
        self.position = (self.robot.lower + self.robot.upper) / 2 if start is None else start
        self.sent: list[np.ndarray] = []
        self.calls: list[str] = []
        self.faults_to_report: tuple[str, ...] = ()

    def _open(self) -> None:
        self.calls.append("open")

    def _enable(self) -> None:
        self.calls.append("enable")

    def _disable(self) -> None:
        self.calls.append("disable")

    def _close(self) -> None:
        self.calls.append("close")

    def _write(self, targets: np.ndarray) -> None:
        self.sent.append(targets.copy())

    def _read(self) -> JointState:
        faults, self.faults_to_report = self.faults_to_report, ()
        return JointState(0.0, self.position.copy(), np.zeros_like(self.position), faults)


@pytest.fixture
def drv(robot: RobotDescription) -> RecordingDriver:
    d = RecordingDriver(robot)
    d.open()
    d.enable()
    yield d
    d.close()


def mid(robot: RobotDescription) -> np.ndarray:
    return (robot.lower + robot.upper) / 2


# --- validation ----------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_target_is_refused_naming_the_joint(drv: RecordingDriver, bad: float) -> None:
    targets = mid(drv.robot)
    targets[drv.robot.index("LH_knee")] = bad
    with pytest.raises(TargetError, match="LH_knee"):
        drv.write_targets(targets)
    assert drv.sent == []


def test_non_finite_target_names_every_bad_joint(drv: RecordingDriver) -> None:
    targets = mid(drv.robot)
    targets[[drv.robot.index("spine_1"), drv.robot.index("LF_roll")]] = np.nan
    with pytest.raises(TargetError, match=r"spine_1.*LF_roll"):
        drv.write_targets(targets)


def test_wrong_number_of_targets_is_refused(drv: RecordingDriver) -> None:
    with pytest.raises(TargetError, match="expected 19 joint targets"):
        drv.write_targets(np.zeros(18))
    assert drv.sent == []


def test_out_of_limit_target_is_clamped_and_counted(robot: RobotDescription) -> None:
    d = RecordingDriver(robot, start=robot.upper.copy())
    d.open()
    d.enable()
    knee = robot.index("RF_knee")
    targets = robot.upper.copy()
    targets[knee] = 10.0
    sent = d.write_targets(targets)
    assert sent[knee] == robot.upper[knee]
    assert d.sent[-1][knee] == robot.upper[knee]
    assert d.counters.position == 1
    assert d.counters.per_joint["RF_knee"] == 1
    assert d.counters.total == 1
    d.close()


def test_target_inside_limits_and_rate_passes_unchanged(drv: RecordingDriver) -> None:
    targets = mid(drv.robot) + 0.5 * drv.robot.max_speed * PERIOD
    sent = drv.write_targets(targets)
    np.testing.assert_array_equal(sent, targets)
    assert drv.counters.total == 0


def test_rate_limit_holds_towards_a_far_target(drv: RecordingDriver) -> None:
    far = drv.robot.upper.copy()
    previous = mid(drv.robot)
    for _ in range(200):
        drv.write_targets(far)
    for sent in drv.sent:
        assert np.all(np.abs(sent - previous) <= drv.robot.max_speed * PERIOD + 1e-12)
        previous = sent
    np.testing.assert_allclose(drv.sent[-1], far)
    assert drv.counters.rate > 0


def test_a_late_tick_may_move_as_far_as_its_measured_period_allows(drv: RecordingDriver) -> None:
    start = mid(drv.robot)
    sent = drv.write_targets(drv.robot.upper, dt=1.5 * PERIOD)
    np.testing.assert_allclose(
        np.abs(sent - start),
        np.minimum(drv.robot.max_speed * 1.5 * PERIOD, drv.robot.upper - start),
    )


def test_a_stalled_loop_never_licenses_more_than_two_periods_of_motion(
    drv: RecordingDriver,
) -> None:
    start = mid(drv.robot)
    sent = drv.write_targets(drv.robot.upper, dt=10.0)
    assert np.all(np.abs(sent - start) <= drv.robot.max_speed * 2 * PERIOD + 1e-12)


def test_first_write_is_rate_limited_from_the_measured_position(robot: RobotDescription) -> None:
    start = robot.lower.copy()
    d = RecordingDriver(robot, start=start)
    d.open()
    d.enable()
    d.write_targets(robot.upper)
    np.testing.assert_allclose(d.sent[0], start + robot.max_speed * PERIOD)
    d.close()


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.lists(finite, min_size=19, max_size=19), min_size=1, max_size=8))
def test_whatever_is_written_the_backend_sees_targets_inside_limits_and_rate(
    robot: RobotDescription, sequence: list[list[float]]
) -> None:
    d = RecordingDriver(robot)
    d.open()
    d.enable()
    previous = d.last_target
    step = robot.max_speed * PERIOD
    for targets in sequence:
        d.write_targets(np.array(targets))
        sent = d.sent[-1]
        assert np.all(sent >= robot.lower) and np.all(sent <= robot.upper)
        assert np.all(np.abs(sent - previous) <= step + 1e-12)
        previous = sent
    d.close()


# --- lifecycle -----------------------------------------------------------------------------------
def test_write_before_open_says_to_call_open(robot: RobotDescription) -> None:
    d = RecordingDriver(robot)
    with pytest.raises(LifecycleError, match=r"call open\(\) first"):
        d.write_targets(mid(robot))


def test_write_before_enable_says_to_call_enable(robot: RobotDescription) -> None:
    d = RecordingDriver(robot)
    d.open()
    with pytest.raises(LifecycleError, match=r"call enable\(\) first"):
        d.write_targets(mid(robot))
    assert d.sent == []
    d.close()


def test_write_after_close_is_a_lifecycle_error(drv: RecordingDriver) -> None:
    drv.close()
    with pytest.raises(LifecycleError, match=r"closed; call open\(\) first"):
        drv.write_targets(mid(drv.robot))


def test_enable_twice_is_a_lifecycle_error(drv: RecordingDriver) -> None:
    with pytest.raises(LifecycleError, match=r"enable\(\) needs state open, but it is enabled"):
        drv.enable()


def test_open_twice_is_a_lifecycle_error(robot: RobotDescription) -> None:
    d = RecordingDriver(robot)
    d.open()
    with pytest.raises(LifecycleError, match="already open"):
        d.open()
    d.close()


def test_disable_when_not_enabled_says_to_enable(robot: RobotDescription) -> None:
    d = RecordingDriver(robot)
    d.open()
    with pytest.raises(LifecycleError, match=r"call enable\(\) first"):
        d.disable()
    d.close()


def test_read_state_when_closed_says_to_open(robot: RobotDescription) -> None:
    with pytest.raises(LifecycleError, match=r"needs open\(\)"):
        RecordingDriver(robot).read_state()


def test_close_twice_is_fine(drv: RecordingDriver) -> None:
    drv.close()
    drv.close()
    assert drv.state is DriverState.CLOSED
    assert drv.calls.count("close") == 1


def test_close_before_open_is_fine(robot: RobotDescription) -> None:
    d = RecordingDriver(robot)
    d.close()
    assert d.calls == []


def test_close_disables_torque_first(drv: RecordingDriver) -> None:
    drv.close()
    assert drv.calls[-2:] == ["disable", "close"]


def test_context_manager_opens_and_closes(robot: RobotDescription) -> None:
    with RecordingDriver(robot) as d:
        assert d.state is DriverState.OPEN
        d.enable()
    assert d.state is DriverState.CLOSED
    assert d.calls == ["open", "enable", "disable", "close"]


def test_context_manager_closes_on_error(robot: RobotDescription) -> None:
    d = RecordingDriver(robot)
    with pytest.raises(RuntimeError), d:
        d.enable()
        raise RuntimeError("boom")
    assert d.state is DriverState.CLOSED


def test_disable_then_enable_again_works(drv: RecordingDriver) -> None:
    drv.disable()
    drv.enable()
    drv.write_targets(mid(drv.robot))
    assert len(drv.sent) == 1


# --- faults --------------------------------------------------------------------------------------
def test_reported_fault_latches_drops_torque_and_refuses_writes(drv: RecordingDriver) -> None:
    drv.faults_to_report = ("LF_knee: overload",)
    js = drv.read_state()
    assert js.faults == ("LF_knee: overload",)
    assert drv.state is DriverState.FAULTED
    assert drv.calls[-1] == "disable"
    assert "LF_knee" in drv.faults[0]
    with pytest.raises(LifecycleError, match=r"close\(\) and open\(\) again"):
        drv.write_targets(mid(drv.robot))


def test_backend_io_error_faults_the_driver(drv: RecordingDriver) -> None:
    def broken(targets: np.ndarray) -> None:
        raise DriverIOError("bus unplugged")

    drv._write = broken  # type: ignore[method-assign]
    with pytest.raises(DriverIOError, match="bus unplugged"):
        drv.write_targets(mid(drv.robot))
    assert drv.state is DriverState.FAULTED
    drv.close()
    assert drv.state is DriverState.CLOSED
