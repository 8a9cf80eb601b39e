"""The ``mujoco`` driver on the real simulation: stepping, latency, torque, modes, calibration errors."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hal.drivers.mujoco import MujocoDriver
from hal.errors import DriverIOError, LifecycleError
from hal.robot import RobotDescription
from hal.types import DriverState
from typedconfig import ConfigError

PERIOD = 0.005


@pytest.fixture
def drv(robot: RobotDescription) -> Iterator[MujocoDriver]:
    d = MujocoDriver(robot, period=PERIOD)
    d.open()
    d.enable()
    yield d
    d.close()


def home(d: MujocoDriver) -> np.ndarray:
    return d.robot.home_qpos(d.model)


def true_positions(d: MujocoDriver) -> np.ndarray:
    with d.locked():
        return d.sim.positions().copy()


def wait_for(condition, what: str, limit: float = 10.0) -> None:
    """Poll until ``condition()`` (a generous limit only guards against a hung test)."""
    give_up = time.monotonic() + limit
    while not condition():
        if time.monotonic() > give_up:
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(0.005)


# --- lockstep ------------------------------------------------------------------------------------
def test_lockstep_advances_exactly_one_period_per_write(drv: MujocoDriver) -> None:
    target = home(drv)
    for k in range(1, 11):
        drv.write_targets(target)
        assert drv.sim_time == pytest.approx(k * PERIOD, abs=1e-12)
        assert drv.read_state().t == pytest.approx(k * PERIOD, abs=1e-12)


def test_lockstep_does_not_advance_on_read(drv: MujocoDriver) -> None:
    drv.write_targets(home(drv))
    t = drv.sim_time
    drv.read_state()
    drv.read_state()
    assert drv.sim_time == t


def test_period_that_is_not_a_multiple_of_the_timestep_is_refused(robot: RobotDescription) -> None:
    with pytest.raises(ConfigError, match=r"0\.004 s.*0\.0025 s"):
        MujocoDriver(robot, period=0.004)


def test_unknown_mode_is_refused(robot: RobotDescription) -> None:
    with pytest.raises(ConfigError, match="lockstep, realtime"):
        MujocoDriver(robot, mode="turbo")


def test_open_starts_at_the_home_keyframe(robot: RobotDescription) -> None:
    with MujocoDriver(robot) as d:
        js = d.read_state()
        np.testing.assert_allclose(js.position, home(d), atol=1e-12)
        assert js.t == 0.0


def test_enabled_servos_hold_the_home_pose_and_the_robot_stands(drv: MujocoDriver) -> None:
    target = home(drv)
    for _ in range(200):  # 1 s
        drv.write_targets(target)
    js = drv.read_state()
    assert np.max(np.abs(js.position - target)) < 0.05
    assert 0.10 < drv.trunk_pose().position[2] < 0.14


def test_servo_tracks_a_new_target(drv: MujocoDriver) -> None:
    target = home(drv)
    i = drv.robot.index("spine_1")
    target[i] = 0.3
    for _ in range(200):
        drv.write_targets(target)
    # a P loop twisting the body against foot friction keeps a small steady-state error
    assert drv.read_state().position[i] == pytest.approx(0.3, abs=0.07)


def test_latency_delays_the_effect_of_a_target_by_the_configured_time(
    robot: RobotDescription,
) -> None:
    latency = 0.02  # 8 physics steps, 4 control periods
    hold_run = MujocoDriver(robot, period=PERIOD, latency=latency)
    step_run = MujocoDriver(robot, period=PERIOD, latency=latency)
    i = robot.index("spine_1")
    with hold_run, step_run:
        hold_run.enable()
        step_run.enable()
        base = home(hold_run)
        moved = base.copy()
        moved[i] += 0.015
        for _ in range(10):
            hold_run.write_targets(base)
            step_run.write_targets(base)
        t_change = step_run.sim_time
        same_until = None
        for _ in range(10):
            hold_run.write_targets(base)
            step_run.write_targets(moved)
            if not np.array_equal(hold_run.read_state().position, step_run.read_state().position):
                same_until = step_run.sim_time
                break
    # The target acts from t_change + latency; its effect shows at the end of that period.
    assert same_until == pytest.approx(t_change + latency + PERIOD, abs=1e-9)


def test_zero_latency_target_acts_in_the_same_period(robot: RobotDescription) -> None:
    with MujocoDriver(robot, period=PERIOD) as a, MujocoDriver(robot, period=PERIOD) as b:
        a.enable()
        b.enable()
        target = home(a)
        moved = target.copy()
        moved[0] += 0.015
        a.write_targets(target)
        b.write_targets(moved)
        assert not np.array_equal(a.read_state().position, b.read_state().position)


def test_negative_latency_is_refused(robot: RobotDescription) -> None:
    with pytest.raises(ValueError, match="latency"):
        MujocoDriver(robot, latency=-0.01)


# --- torque --------------------------------------------------------------------------------------
def test_torque_off_makes_the_joints_limp(drv: MujocoDriver) -> None:
    standing = drv.trunk_pose().position[2]
    drv.disable()
    drv.advance(1.0)
    assert drv.sim_time == pytest.approx(1.0)
    assert np.all(drv.data.actuator_force == 0.0)
    assert drv.trunk_pose().position[2] < standing - 0.03
    assert np.max(np.abs(drv.read_state().position - home(drv))) > 0.2


def test_torque_on_again_holds_where_the_joints_are(drv: MujocoDriver) -> None:
    drv.disable()
    drv.advance(0.5)
    slumped = drv.read_state().position
    drv.enable()
    np.testing.assert_allclose(drv.last_target, np.clip(slumped, drv.robot.lower, drv.robot.upper))
    drv.advance(0.5)
    assert np.max(np.abs(drv.read_state().position - slumped)) < 0.1


def test_close_leaves_torque_off(robot: RobotDescription) -> None:
    d = MujocoDriver(robot)
    d.open()
    d.enable()
    d.close()
    assert not d.sim.torque


def test_advance_is_refused_in_realtime_mode(robot: RobotDescription) -> None:
    with (
        MujocoDriver(robot, mode="realtime") as d,
        pytest.raises(LifecycleError, match="lockstep"),
    ):
        d.advance(0.1)


# --- realtime ------------------------------------------------------------------------------------
def test_realtime_sim_time_advances_by_itself_and_stops_on_close(robot: RobotDescription) -> None:
    d = MujocoDriver(robot, period=PERIOD, mode="realtime")
    d.open()
    d.enable()
    wait_for(lambda: d.sim_time > 0.05, "realtime sim time to advance")
    target = home(d)
    t0 = d.sim_time
    d.write_targets(target)  # a write only sets targets; it does not step
    assert d.read_state().t >= t0
    threads = [t for t in threading.enumerate() if t.name == "mujoco-physics"]
    assert len(threads) == 1
    d.close()
    assert not threads[0].is_alive()
    stopped = d.sim_time
    time.sleep(0.05)
    assert d.sim_time == stopped


def test_realtime_sim_time_never_runs_ahead_of_the_wall_clock(robot: RobotDescription) -> None:
    d = MujocoDriver(robot, period=PERIOD, mode="realtime")
    t_open = time.perf_counter()
    with d:
        wait_for(lambda: d.sim_time > 0.1, "0.1 s of sim time")
        sim = d.sim_time
        elapsed = time.perf_counter() - t_open
    # paced by absolute deadlines: a loaded machine can only make it lag, never lead
    assert sim <= elapsed + PERIOD


def test_realtime_physics_keeps_the_robot_standing(robot: RobotDescription) -> None:
    with MujocoDriver(robot, period=PERIOD, mode="realtime") as d:
        d.enable()
        target = home(d)
        wait_for(lambda: (d.write_targets(target) is not None) and d.sim_time > 0.3, "0.3 s sim")
        assert 0.10 < d.trunk_pose().position[2] < 0.14


def test_realtime_close_twice_and_reopen(robot: RobotDescription) -> None:
    d = MujocoDriver(robot, mode="realtime")
    d.open()
    d.close()
    d.close()
    d.open()
    wait_for(lambda: d.sim_time > 0.01, "sim time after reopen")
    d.close()


# --- calibration errors --------------------------------------------------------------------------
def test_joint_offsets_and_directions_shape_the_reading(robot: RobotDescription) -> None:
    offsets = {"spine_1": 0.1, "LF_knee": -0.05}
    directions = {"spine_1": -1, "RH_roll": -1}
    with MujocoDriver(robot, joint_offsets=offsets, joint_directions=directions) as d:
        true = true_positions(d)
        reading = d.read_state().position
        expected = true.copy()
        for name, sign in directions.items():
            expected[robot.index(name)] *= sign
        for name, off in offsets.items():
            expected[robot.index(name)] += off
        np.testing.assert_allclose(reading, expected, atol=1e-12)


def test_commands_round_trip_through_a_miscalibrated_servo(robot: RobotDescription) -> None:
    i = robot.index("spine_1")
    d = MujocoDriver(robot, joint_offsets={"spine_1": 0.1}, joint_directions={"spine_1": -1})
    with d:
        d.enable()
        target = d.read_state().position
        target[i] = 0.3  # servo frame
        for _ in range(200):
            d.write_targets(target)
        assert d.read_state().position[i] == pytest.approx(0.3, abs=0.07)
        # the true joint went to direction * (command - offset)
        assert true_positions(d)[i] == pytest.approx(-(0.3 - 0.1), abs=0.07)


def test_unknown_joint_in_offsets_is_refused(robot: RobotDescription) -> None:
    with pytest.raises(ConfigError, match=r"joint_offsets\.tail.*known joints: spine_1"):
        MujocoDriver(robot, joint_offsets={"tail": 0.1})


def test_direction_other_than_plus_minus_one_is_refused(robot: RobotDescription) -> None:
    with pytest.raises(ConfigError, match=r"joint_directions\.LF_yaw.*\+1 or -1"):
        MujocoDriver(robot, joint_directions={"LF_yaw": 0.5})


# --- world quantities ----------------------------------------------------------------------------
def test_trunk_pose_at_home_is_upright_at_the_keyframe_height(drv: MujocoDriver) -> None:
    pose = drv.trunk_pose()
    np.testing.assert_allclose(pose.position, [0.0, 0.0, 0.1254], atol=1e-9)
    np.testing.assert_allclose(pose.quaternion, [1.0, 0.0, 0.0, 0.0], atol=1e-9)
    assert pose.t == drv.sim_time


def test_trunk_pose_follows_the_simulation(drv: MujocoDriver) -> None:
    for _ in range(40):
        drv.write_targets(home(drv))
    pose = drv.trunk_pose()
    assert pose.t == pytest.approx(0.2)
    with drv.locked():
        np.testing.assert_allclose(pose.position, drv.data.qpos[:3], atol=1e-12)


def test_com_of_the_standing_robot_lies_between_the_feet(drv: MujocoDriver) -> None:
    com = drv.com()
    feet = np.array(list(drv.foot_positions().values()))
    assert feet[:, 0].min() < com[0] < feet[:, 0].max()
    assert feet[:, 1].min() < com[1] < feet[:, 1].max()
    assert 0.05 < com[2] < 0.2


def test_standing_robot_has_all_four_feet_on_the_floor(drv: MujocoDriver) -> None:
    for _ in range(20):
        drv.write_targets(home(drv))
    assert drv.foot_contacts() == {"LF": True, "RF": True, "LH": True, "RH": True}
    for leg, pos in drv.foot_positions().items():
        assert pos[2] == pytest.approx(0.012, abs=0.003), leg


def test_feet_in_the_air_have_no_contact(drv: MujocoDriver) -> None:
    with drv.locked():
        drv.data.qpos[2] += 0.2
    drv.write_targets(home(drv))
    assert drv.foot_contacts() == {"LF": False, "RF": False, "LH": False, "RH": False}


def test_nominal_stance_body_width_is_the_papers(drv: MujocoDriver) -> None:
    feet = drv.foot_positions()
    assert feet["LF"][1] - feet["RF"][1] == pytest.approx(0.467, abs=0.005)


# --- reset, randomization, hooks -----------------------------------------------------------------
def test_reset_returns_to_the_keyframe_and_zero_time(drv: MujocoDriver) -> None:
    target = home(drv)
    target[0] = 0.3
    for _ in range(50):
        drv.write_targets(target)
    drv.reset()
    assert drv.sim_time == 0.0
    np.testing.assert_allclose(drv.read_state().position, home(drv), atol=1e-12)
    np.testing.assert_allclose(drv.last_target, home(drv), atol=1e-12)
    assert drv.state is DriverState.ENABLED


def test_randomize_scales_nominal_values_on_reset(drv: MujocoDriver) -> None:
    friction0 = drv.model.geom_friction.copy()
    mass0 = drv.model.body_mass.copy()
    kp0 = drv.model.actuator_gainprm[:, 0].copy()
    drv.randomize(friction_scale=0.5, mass_scale=1.2, kp_scale=0.8, latency=0.01)
    drv.reset()
    np.testing.assert_allclose(drv.model.geom_friction, friction0 * 0.5)
    np.testing.assert_allclose(drv.model.body_mass, mass0 * 1.2)
    np.testing.assert_allclose(drv.model.actuator_gainprm[:, 0], kp0 * 0.8)
    np.testing.assert_allclose(drv.model.actuator_biasprm[:, 1], -kp0 * 0.8)
    assert drv.latency == 0.01
    drv.randomize()
    drv.reset()
    np.testing.assert_allclose(drv.model.geom_friction, friction0)
    np.testing.assert_allclose(drv.model.body_mass, mass0)
    np.testing.assert_allclose(drv.model.actuator_gainprm[:, 0], kp0)
    assert drv.latency == 0.0


def test_randomize_ranges_are_sampled_reproducibly_from_the_seed(robot: RobotDescription) -> None:
    draws = []
    for _ in range(2):
        d = MujocoDriver(robot, seed=7)
        d.randomize(friction_scale=(0.7, 1.3))
        scales = []
        for _ in range(3):
            d.reset()
            scales.append(d.model.geom_friction[0, 0] / 1.0)
        draws.append(scales)
    assert draws[0] == draws[1]
    assert len(set(draws[0])) == 3


def test_randomize_refuses_a_bad_range(drv: MujocoDriver) -> None:
    with pytest.raises(ValueError, match="mass_scale"):
        drv.randomize(mass_scale=(1.2, 0.8))


def test_scene_overrides_set_model_fields(robot: RobotDescription) -> None:
    d = MujocoDriver(robot, period=0.005, scene_overrides={"opt.timestep": 0.001})
    assert d.model.opt.timestep == 0.001
    d.open()
    d.enable()
    d.write_targets(home(d))
    assert d.sim_time == pytest.approx(0.005)
    d.close()


def test_unknown_scene_override_is_refused(robot: RobotDescription) -> None:
    with pytest.raises(ConfigError, match=r"opt\.warp"):
        MujocoDriver(robot, scene_overrides={"opt.warp": 1})


def test_step_hook_runs_once_per_control_period(robot: RobotDescription) -> None:
    times: list[float] = []
    with MujocoDriver(robot, step_hook=lambda m, d: times.append(d.time)) as drv:
        drv.enable()
        for _ in range(3):
            drv.write_targets(home(drv))
    assert times == pytest.approx([0.005, 0.010, 0.015])


def test_locked_is_reentrant(drv: MujocoDriver) -> None:
    with drv.locked(), drv.locked():
        assert drv.trunk_pose().t == drv.sim_time


# --- faults --------------------------------------------------------------------------------------
def test_injected_fault_is_reported_once_and_faults_the_driver(drv: MujocoDriver) -> None:
    drv.inject_fault("LF_knee", "overload")
    js = drv.read_state()
    assert js.faults == ("LF_knee: overload",)
    assert drv.state is DriverState.FAULTED
    assert not drv.sim.torque
    assert drv.read_state().faults == ()
    with pytest.raises(LifecycleError):
        drv.write_targets(home(drv))


def test_inject_fault_on_an_unknown_joint_is_refused(drv: MujocoDriver) -> None:
    with pytest.raises(ValueError, match="known joints"):
        drv.inject_fault("wing", "broken")


def test_diverged_physics_is_a_driver_io_error_naming_the_warning(
    drv: MujocoDriver, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the cwd
    with drv.locked():
        drv.data.qvel[6] = np.nan
    with pytest.raises(DriverIOError, match="mjWARN_BADQVEL"):
        drv.write_targets(home(drv))
    assert drv.state is DriverState.FAULTED
    assert not drv.sim.torque


def test_nan_state_is_a_driver_io_error_on_read(drv: MujocoDriver) -> None:
    with drv.locked():
        drv.data.qpos[9] = np.nan
    with pytest.raises(DriverIOError, match=r"qpos\[9\]"):
        drv.read_state()


def test_close_and_open_recovers_from_a_divergence(
    drv: MujocoDriver, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with drv.locked():
        drv.data.qvel[:] = 1e20
    with pytest.raises(DriverIOError, match=r"diverged.*close\(\) and open\(\)"):
        drv.write_targets(home(drv))
    drv.close()
    drv.open()
    drv.enable()
    drv.write_targets(home(drv))
    assert drv.read_state().t == pytest.approx(PERIOD)


def test_set_joint_offsets_replaces_the_injected_offsets(robot: RobotDescription) -> None:
    with MujocoDriver(robot, joint_offsets={"LF_knee": -0.05}) as d:
        true = true_positions(d)
        d.set_joint_offsets({"spine_2": 0.04})
        reading = d.read_state().position
        assert reading[robot.index("spine_2")] == pytest.approx(true[robot.index("spine_2")] + 0.04)
        assert reading[robot.index("LF_knee")] == pytest.approx(true[robot.index("LF_knee")])
        d.set_joint_offsets({})
        np.testing.assert_allclose(d.read_state().position, true_positions(d), atol=1e-12)


def test_set_joint_offsets_refuses_an_unknown_joint(robot: RobotDescription) -> None:
    with MujocoDriver(robot) as d, pytest.raises(ConfigError, match=r"joint_offsets\.tail"):
        d.set_joint_offsets({"tail": 0.1})
