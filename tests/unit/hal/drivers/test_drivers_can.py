"""The can driver's own behaviour: config validation, calibration mapping, multi-channel, zeroing."""

from __future__ import annotations

import dataclasses
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml

from hal.drivers.can import CanDriver, load_can_config
from hal.emulators.can_motor import emulate_driver_buses
from hal.errors import DriverIOError, DriverTimeoutError
from hal.types import DriverState
from typedconfig import ConfigError


def virtual_driver(robot, **kw):
    cfg = dataclasses.replace(load_can_config(robot), interface="virtual", reply_timeout=0.05)
    tag = uuid.uuid4().hex[:8]
    return CanDriver(
        robot, config=cfg, channel_map={c: f"{tag}-{c}" for c in ("can0", "can1")}, **kw
    )


def write_buses(tmp_path: Path, can: dict) -> Path:
    path = tmp_path / "buses.yaml"
    path.write_text(yaml.safe_dump({"can": can}))
    return path


def test_shipped_config_splits_the_motors_over_two_channels(robot):
    cfg = load_can_config(robot)
    channels = [j.channel for j in cfg.joints.values()]
    assert sorted(set(channels)) == ["can0", "can1"]
    assert len(cfg.joints) == 19


def test_unknown_motor_model_names_the_key_and_the_known_models(robot, tmp_path):
    joints = {n: {"model": "AK80-6_V2", "channel": "can0"} for n in robot.joint_names}
    joints["LF_knee"]["model"] = "AK99"
    with pytest.raises(ConfigError, match=r"can\.joints\.LF_knee\.model.*mini_cheetah"):
        load_can_config(robot, write_buses(tmp_path, {"joints": joints}))


def test_a_joint_without_an_actuator_entry_is_a_config_error(robot, tmp_path):
    joints = {n: {"model": "AK80-6_V2", "channel": "can0"} for n in robot.joint_names[1:]}
    with pytest.raises(ConfigError, match="spine_1"):
        load_can_config(robot, write_buses(tmp_path, {"joints": joints}))


def test_out_of_range_gain_names_the_allowed_range(robot, tmp_path):
    joints = {n: {"model": "AK80-6_V2", "channel": "can0"} for n in robot.joint_names}
    with pytest.raises(ConfigError, match=r"kp.*allowed \[0.0, 500.0\]"):
        load_can_config(robot, write_buses(tmp_path, {"joints": joints, "kp": 900.0}))


def test_open_without_motors_names_the_first_missing_joint(robot):
    driver = virtual_driver(robot)
    with pytest.raises(DriverTimeoutError, match="spine_1"):
        driver.open()
    assert driver.state is DriverState.CLOSED


def test_unknown_interface_is_a_driver_io_error_with_a_hint(robot):
    cfg = dataclasses.replace(load_can_config(robot), interface="no-such-interface")
    driver = CanDriver(robot, config=cfg)
    with pytest.raises(DriverIOError, match="no-such-interface"):
        driver.open()


def test_calibration_maps_joint_targets_into_the_motor_frame(robot):
    calibration = {"LF_yaw": {"direction": -1, "offset": 0.2}}
    driver = virtual_driver(robot, calibration=calibration)
    buses = emulate_driver_buses(driver)
    for bus in buses.values():
        bus.start()
    try:
        driver.open()
        driver.enable()
        i = robot.index("LF_yaw")
        target = driver.last_target
        target[i] = 0.05
        for _ in range(60):
            driver.write_targets(target)
        state = driver.read_state()
        motor = buses["can0"].motors[robot.servo_ids[i]]
        assert motor.position == pytest.approx(-0.05 + 0.2, abs=1e-3)
        assert state.position[i] == pytest.approx(0.05, abs=1e-3)
    finally:
        driver.close()
        for bus in buses.values():
            bus.stop()


def test_each_motor_gets_exactly_one_frame_per_tick_on_its_own_channel(robot):
    driver = virtual_driver(robot)
    buses = emulate_driver_buses(driver)
    for bus in buses.values():
        bus.start()
    try:
        driver.open()
        driver.enable()
        before = {c: b.frames_received for c, b in buses.items()}
        for _ in range(10):
            driver.write_targets(driver.last_target)
            driver.read_state()
        counts = {c: b.frames_received - before[c] for c, b in buses.items()}
        assert counts == {"can0": 10 * 11, "can1": 10 * 8}
    finally:
        driver.close()
        for bus in buses.values():
            bus.stop()


def test_set_zero_makes_the_present_position_zero(robot):
    driver = virtual_driver(robot)
    buses = emulate_driver_buses(driver, initial={"spine_1": 0.3})
    for bus in buses.values():
        bus.start()
    try:
        driver.open()
        assert driver.read_state().position[0] == pytest.approx(0.3, abs=1e-3)
        driver.set_zero(("spine_1",))
        assert driver.read_state().position[0] == pytest.approx(0.0, abs=1e-3)
        assert np.isfinite(driver.measured_torque).all()
    finally:
        driver.close()
        for bus in buses.values():
            bus.stop()
