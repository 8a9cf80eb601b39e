"""Dynamixel servo-side limits, calibration range checks, wrong-id replies and hardware errors."""

from __future__ import annotations

import numpy as np
import pytest

from hal.drivers import dynamixel_protocol as dx
from hal.drivers.dynamixel import DynamixelDriver
from hal.emulators.dynamixel_chain import EmulatedDynamixelChain
from hal.errors import DriverIOError, ServoFaultError
from hal.types import DriverState
from typedconfig import ConfigError


@pytest.fixture
def chain(robot):
    emu = EmulatedDynamixelChain(robot.servo_ids).start()
    yield emu
    emu.stop()


def knee_id(robot) -> int:
    return robot.servo_ids[robot.index("LF_knee")]


def test_a_calibration_that_puts_a_limit_beyond_the_encoder_range_is_refused_at_load(robot):
    with pytest.raises(ConfigError, match=r"LF_knee.*offset 1 rad.*4199\.3.*0\.\.4095"):
        DynamixelDriver(robot, calibration={"LF_knee": {"offset": 1.0}})


def test_a_reversed_joint_is_checked_on_the_side_it_maps_to(robot):
    with pytest.raises(ConfigError, match=r"LF_knee.*direction -1.*ticks -1.*outside"):
        DynamixelDriver(robot, calibration={"LF_knee": {"direction": -1, "offset": -1.0}})


def test_open_writes_the_calibrated_limits_as_servo_position_limits(robot, chain):
    calibration = {"LF_knee": {"offset": 0.5}, "LF_yaw": {"direction": -1}}
    with DynamixelDriver(robot, port=chain.port, calibration=calibration) as driver:
        knee = chain.servos[knee_id(robot)]
        lo, hi = dx.rad_to_ticks_exact(0.5), dx.rad_to_ticks_exact(2.3 + 0.5)
        assert knee.get_int(dx.MIN_POSITION_LIMIT) == int(np.floor(lo))
        assert knee.get_int(dx.MAX_POSITION_LIMIT) == int(np.ceil(hi))
        assert driver.read_register("LF_knee", dx.MAX_POSITION_LIMIT) == int(np.ceil(hi))
        yaw = chain.servos[robot.servo_ids[robot.index("LF_yaw")]]
        assert yaw.get_int(dx.MIN_POSITION_LIMIT) == int(np.floor(dx.rad_to_ticks_exact(-0.9)))


def test_the_servo_refuses_a_goal_outside_its_written_limits(robot, chain):
    from dynamixel_sdk import PacketHandler, PortHandler

    with DynamixelDriver(robot, port=chain.port):
        pass
    port = PortHandler(chain.port)
    assert port.openPort()
    try:
        result, error = PacketHandler(2.0).write4ByteTxRx(
            port, knee_id(robot), dx.GOAL_POSITION[0], dx.rad_to_ticks(2.6)
        )
    finally:
        port.closePort()
    assert (result, error) == (0, 6)  # data limit error


def test_a_limit_the_servo_does_not_keep_is_an_error_naming_the_joint(robot, chain):
    knee = chain.servos[knee_id(robot)]
    original = knee.write

    def eeprom_locked(addr: int, data: bytes) -> int:
        if addr == dx.MAX_POSITION_LIMIT[0]:
            return 0  # acknowledged, not stored
        return original(addr, data)

    knee.write = eeprom_locked  # type: ignore[method-assign]
    driver = DynamixelDriver(robot, port=chain.port)
    with pytest.raises(DriverIOError, match=r"LF_knee.*Max Position Limit \d+, read back 4095"):
        driver.open()
    assert driver.state is DriverState.CLOSED


def test_a_status_packet_from_another_id_is_an_error_naming_both(robot, chain):
    chain.servos[knee_id(robot)].answer_as = 99
    driver = DynamixelDriver(robot, port=chain.port)
    with pytest.raises(DriverIOError, match=r"LF_knee.*id 13.*from id 99 \(not in robot.yaml\)"):
        driver.open()


def test_a_status_packet_with_a_known_id_in_a_single_read_names_that_joint(robot, chain):
    chain.servos[knee_id(robot)].answer_as = 20
    driver = DynamixelDriver(robot, port=chain.port)
    with pytest.raises(DriverIOError, match=r"id 13.*from id 20 \(joint 'RF_yaw'\)"):
        driver.open()


@pytest.mark.parametrize(
    ("bit", "text"),
    [
        (0, "input voltage error"),
        (2, "overheating"),
        (3, "motor encoder error"),
        (4, "electrical shock"),
        (5, "overload"),
    ],
)
def test_hardware_error_bits_become_the_fault_text(robot, chain, bit, text):
    with DynamixelDriver(robot, port=chain.port) as driver:
        driver.enable()
        chain.servos[knee_id(robot)].set_hardware_error(1 << bit)
        with pytest.raises(ServoFaultError, match=rf"LF_knee.*{text}"):
            driver.write_targets(driver.last_target)
            driver.read_state()
        assert driver.state is DriverState.FAULTED


def test_a_joint_resting_below_its_limit_is_brought_inside_at_the_rate_limit(robot):
    knee = robot.index("LF_knee")
    with (
        EmulatedDynamixelChain(robot.servo_ids, initial={knee_id(robot): -0.25}) as emu,
        DynamixelDriver(robot, port=emu.port) as driver,
    ):
        driver.enable()
        servo = emu.servos[knee_id(robot)]
        assert dx.signed32(servo.get_int(dx.MIN_POSITION_LIMIT)) <= dx.rad_to_ticks(-0.25)
        previous = driver.last_target
        step = robot.max_speed * driver.period
        target = np.clip(previous, robot.lower, robot.upper)
        for _ in range(20):
            sent = driver.write_targets(target)
            assert np.all(np.abs(sent - previous) <= step + 1e-12)
            previous = sent
        assert previous[knee] == pytest.approx(0.0)
        driver.read_state()  # a read is answered after the goals before it were applied
        assert dx.signed32(servo.get_int(dx.GOAL_POSITION)) == dx.rad_to_ticks(0.0)


def test_enable_turns_torque_on_only_for_the_chosen_joints(robot, chain):
    with DynamixelDriver(robot, port=chain.port) as driver:
        driver.enable(joints=("LF_knee",))
        on = [i for i, s in chain.servos.items() if s.torque_on]
        assert on == [knee_id(robot)]
