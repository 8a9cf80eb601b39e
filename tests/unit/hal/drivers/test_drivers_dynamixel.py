"""The dynamixel driver's own behaviour: config, port errors, units, refusal to enable."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
import yaml

from hal.drivers import dynamixel_protocol as dx
from hal.drivers.dynamixel import DynamixelDriver, load_dynamixel_config
from hal.emulators.dynamixel_chain import EmulatedDynamixelChain
from hal.errors import DriverIOError, ServoFaultError
from hal.types import DriverState
from typedconfig import ConfigError


@pytest.fixture
def chain(robot):
    emu = EmulatedDynamixelChain(robot.servo_ids).start()
    yield emu
    emu.stop()


def test_unsupported_baud_rate_lists_the_allowed_ones(robot, tmp_path: Path):
    path = tmp_path / "buses.yaml"
    path.write_text(yaml.safe_dump({"dynamixel": {"baudrate": 250000}}))
    with pytest.raises(ConfigError, match=r"dynamixel\.baudrate.*1000000"):
        load_dynamixel_config(robot, path)


def test_absent_port_is_a_driver_io_error_naming_it(robot):
    driver = DynamixelDriver(robot, port="/dev/does-not-exist")
    with pytest.raises(DriverIOError, match="/dev/does-not-exist"):
        driver.open()


def test_sdk_port_handler_works_on_a_pty(chain):
    from dynamixel_sdk import PacketHandler, PortHandler

    port = PortHandler(chain.port)
    assert port.openPort()
    try:
        model, result, error = PacketHandler(2.0).ping(port, 10)
        assert (model, result, error) == (dx.XM430_W350_MODEL, 0, 0)
    finally:
        port.closePort()


def test_positions_are_read_in_radians_from_2048_centred_ticks(robot, chain):
    chain.servos[10].set_int(dx.PRESENT_POSITION, 2048 + 1024)
    with DynamixelDriver(robot, port=chain.port) as driver:
        state = driver.read_state()
    assert state.position[robot.index("LF_yaw")] == pytest.approx(math.pi / 2)


def test_open_puts_a_servo_back_into_position_control_mode(robot, chain):
    chain.servos[21].write(dx.OPERATING_MODE[0], b"\x01")  # velocity mode
    with DynamixelDriver(robot, port=chain.port):
        pass
    assert chain.servos[21].table[dx.OPERATING_MODE[0]] == dx.POSITION_CONTROL_MODE


def test_missing_servo_at_open_names_its_joint(robot, chain):
    chain.servos[42].missing = True
    driver = DynamixelDriver(robot, port=chain.port)
    with pytest.raises(DriverIOError, match="RH_twist"):
        driver.open()
    assert driver.state is DriverState.CLOSED


def test_enable_refuses_when_a_servo_has_a_latched_hardware_error(robot, chain):
    with DynamixelDriver(robot, port=chain.port) as driver:
        chain.servos[2].set_hardware_error(1 << 2)  # overheating
        with pytest.raises(ServoFaultError, match="spine_2"):
            driver.enable()
        assert driver.state is DriverState.FAULTED


def test_enable_sets_goals_to_present_positions_before_torque_on(robot, chain):
    chain.servos[13].set_int(dx.PRESENT_POSITION, 2600)
    chain.servos[13].set_int(dx.GOAL_POSITION, 100)  # a stale goal left by someone else
    with DynamixelDriver(robot, port=chain.port) as driver:
        driver.enable()
        assert chain.servos[13].get_int(dx.GOAL_POSITION) == 2600


def test_open_zeroes_the_factory_return_delay(robot, chain):
    assert chain.servos[30].table[dx.RETURN_DELAY_TIME[0]] == 250
    with DynamixelDriver(robot, port=chain.port):
        pass
    assert all(s.table[dx.RETURN_DELAY_TIME[0]] == 0 for s in chain.servos.values())


def test_nineteen_servos_fit_a_5_ms_tick_only_above_1_mbaud():
    assert dx.tick_wire_time(19, 8, 1_000_000) > 0.005
    assert dx.tick_wire_time(19, 8, 4_000_000) < 0.0015


def test_failed_enable_leaves_no_servo_with_torque_on(robot, chain):
    with DynamixelDriver(robot, port=chain.port) as driver:
        driver.read_state()
        chain.servos[2].missing = True  # hears the broadcasts, never answers
        with pytest.raises(DriverIOError, match="spine_2"):
            driver.enable()
        # The torque-off broadcast has no reply; wait (bounded) for the emulator to apply it.
        deadline = time.monotonic() + 2.0
        while any(s.torque_on for s in chain.servos.values()) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert not any(s.torque_on for s in chain.servos.values())
