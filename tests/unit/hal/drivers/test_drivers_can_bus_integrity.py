"""The can driver trusts only real replies and sees bus faults (emulated MIT motors, virtual bus).

A foreign node on the bus is a python-can virtual bus of its own that answers every command
frame with a forged 6-byte frame carrying the commanded motor's id, as another device's traffic
could; error frames are sent the way SocketCAN reports them (linux/can/error.h classes).
"""

from __future__ import annotations

import dataclasses
import threading
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.drivers import can_errors as ce
from hal.drivers.can import CanDriver, load_can_config
from hal.drivers.mit_protocol import MOTOR_MODELS, MitReply, pack_reply
from hal.emulators.can_motor import MotorFault, emulate_driver_buses
from hal.errors import DriverIOError, DriverTimeoutError, TargetError
from hal.types import DriverState
from typedconfig import ConfigError

FORGED_RAD = 2.038


class ForeignNode:
    """Another node: for every command frame it sees, sends a forged reply-like frame."""

    def __init__(self, channel: str, arbitration_id: int, length: int = 6) -> None:
        import can

        self.bus = can.Bus(interface="virtual", channel=channel)
        self.arbitration_id = arbitration_id
        self.length = length
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="foreign-node", daemon=True)

    def __enter__(self) -> ForeignNode:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.bus.shutdown()

    def _serve(self) -> None:
        import can

        model = MOTOR_MODELS["AK80-9_V2"]
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None or msg.arbitration_id == self.arbitration_id or len(msg.data) != 8:
                continue
            data = pack_reply(MitReply(msg.arbitration_id, FORGED_RAD, 0.0, 0.0), model)
            data = (data + bytes(8))[: self.length]
            self.bus.send(
                can.Message(arbitration_id=self.arbitration_id, data=data, is_extended_id=False)
            )
            self.sent += 1


def make_driver(robot, config=None, **kw) -> CanDriver:
    cfg = config or load_can_config(robot)
    cfg = dataclasses.replace(cfg, interface="virtual", reply_timeout=0.05)
    tag = uuid.uuid4().hex[:8]
    channel_map = {c: f"integrity-{tag}-{c}" for c in ("can0", "can1")}
    return CanDriver(robot, config=cfg, channel_map=channel_map, **kw)


@pytest.fixture
def rig(robot):
    """An opened, enabled can driver with emulated motors resting at mid-range."""
    driver = make_driver(robot)
    mid = {
        n: 0.5 * (lo + hi)
        for n, lo, hi in zip(robot.joint_names, robot.lower, robot.upper, strict=True)
    }
    buses = emulate_driver_buses(driver, initial=mid)
    for bus in buses.values():
        bus.start()
    driver.open()
    driver.enable()
    yield driver, buses
    driver.close()
    for bus in buses.values():
        bus.stop()


def hold(driver, ticks: int) -> list[np.ndarray]:
    seen = []
    for _ in range(ticks):
        driver.write_targets(driver.last_target)
        seen.append(driver.read_state().position)
    return seen


@pytest.mark.parametrize("arbitration_id", [0x5A5, 0x001, 0x00D])
def test_foreign_frames_carrying_a_motor_id_never_become_state(rig, robot, arbitration_id):
    driver, buses = rig
    truth = driver.read_state().position.copy()
    with ForeignNode(buses["can1"].channel, arbitration_id) as node:
        seen = hold(driver, 30)
    assert node.sent > 0
    for position in seen:
        np.testing.assert_allclose(position, truth, atol=1e-3)
    assert driver.bus_stats()["can1"].stray > 0


def test_frames_on_the_reply_id_with_the_wrong_length_are_stray(rig):
    driver, buses = rig
    truth = driver.read_state().position.copy()
    with ForeignNode(buses["can0"].channel, 0x000, length=8):
        seen = hold(driver, 20)
    for position in seen:
        np.testing.assert_allclose(position, truth, atol=1e-3)
    assert driver.bus_stats()["can0"].stray > 0


def test_a_silent_motor_times_out_while_foreign_frames_carry_its_id(rig, robot):
    driver, buses = rig
    knee_id = robot.servo_ids[robot.index("LF_knee")]
    buses["can0"].set_fault(knee_id, MotorFault.NO_REPLY)
    with (
        ForeignNode(buses["can0"].channel, 0x5A5) as node,
        pytest.raises(DriverTimeoutError, match="LF_knee") as info,
    ):
        hold(driver, 5)
    assert node.sent > 0
    assert "stray" in str(info.value)
    assert driver.state is DriverState.FAULTED
    assert driver.bus_stats()["can0"].timeouts >= 1


def test_a_reply_for_a_motor_without_a_request_is_stray(rig, robot):
    driver, buses = rig
    model = MOTOR_MODELS["AK80-6_V2"]
    hold(driver, 2)
    before = driver.bus_stats()["can1"].stray
    # A reply-shaped frame on the host id for a motor of can0, sent on can1.
    frame = pack_reply(MitReply(robot.servo_ids[0], 1.0, 0.0, 0.0), model)
    buses["can1"].send_foreign(0x000, frame)
    hold(driver, 2)
    assert driver.bus_stats()["can1"].stray == before + 1


def test_a_bus_off_error_frame_faults_within_two_ticks_naming_the_channel(rig):
    driver, buses = rig
    hold(driver, 2)
    buses["can1"].send_error_frame(ce.CAN_ERR_BUSOFF)
    with pytest.raises(DriverIOError, match=r"channel 'can1'.*bus-off"):
        hold(driver, 2)
    assert driver.state is DriverState.FAULTED
    assert "can1" in driver.faults[-1]
    assert driver.bus_stats()["can1"].bus_off == 1


def test_error_passive_is_counted_and_reported_without_a_fault(rig):
    driver, buses = rig
    passive = ce.CAN_ERR_CRTL_RX_PASSIVE | ce.CAN_ERR_CRTL_TX_PASSIVE
    buses["can0"].send_error_frame(ce.CAN_ERR_CRTL, passive, 130, 4)
    hold(driver, 3)
    stats = driver.bus_stats()["can0"]
    assert driver.state is DriverState.ENABLED
    assert (stats.error_frames, stats.error_passive) == (1, 1)
    assert "error-passive" in stats.last_error
    assert "130/4" in stats.last_error


def test_bus_stats_count_frames_and_reply_latency(rig, robot):
    driver, _ = rig
    hold(driver, 10)
    stats = driver.bus_stats()
    n0 = sum(1 for m in driver.motors if m.channel == "can0")
    assert stats["can0"].rx >= 10 * n0
    assert stats["can0"].tx >= stats["can0"].rx
    assert stats["can0"].latency_p50_s is not None
    assert stats["can0"].latency_p50_s <= stats["can0"].latency_p99_s
    assert stats["can0"].timeouts == 0


def buses_with_channels(robot, tmp_path: Path, channels: dict) -> Path:
    """The shipped can section with a ``channels`` section added, written to tmp_path."""
    joints = {n: dataclasses.asdict(j) for n, j in load_can_config(robot).joints.items()}
    path = tmp_path / "buses.yaml"
    path.write_text(yaml.safe_dump({"can": {"joints": joints, "channels": channels}}))
    return path


@pytest.fixture
def reply_id_rig(robot, tmp_path: Path):
    """Factory: a driver whose channels are configured as given, and its emulated motors."""
    made = []

    def make(channels: dict):
        path = buses_with_channels(robot, tmp_path, channels)
        driver = make_driver(robot, load_can_config(robot, path))
        buses = emulate_driver_buses(driver)
        made.append((driver, buses))
        return driver, buses

    yield make
    for driver, buses in made:
        driver.close()
        for bus in buses.values():
            bus.stop()


def test_motors_answer_on_the_configured_reply_id(reply_id_rig):
    driver, buses = reply_id_rig({"can1": {"reply_id": 0x10}})
    assert driver.reply_ids == {"can0": 0, "can1": 0x10}
    for bus in buses.values():
        bus.start()
    driver.open()
    assert driver.bus_stats()["can1"].rx == 8


def test_replies_on_another_id_than_the_configured_one_are_a_timeout(reply_id_rig):
    driver, buses = reply_id_rig({"can0": {"reply_id": 0x10}})
    buses["can0"].host_id = 0  # firmware left at the default host id
    for bus in buses.values():
        bus.start()
    with pytest.raises(DriverTimeoutError, match="reply id 0x10"):
        driver.open()


def test_a_channel_no_joint_uses_is_a_config_error(robot, tmp_path: Path):
    path = buses_with_channels(robot, tmp_path, {"can7": {}})
    with pytest.raises(ConfigError, match=r"can\.channels\.can7.*can0, can1"):
        load_can_config(robot, path)


def test_a_reply_id_beyond_11_bits_is_a_config_error(robot, tmp_path: Path):
    path = buses_with_channels(robot, tmp_path, {"can0": {"reply_id": 4096}})
    with pytest.raises(ConfigError, match=r"can\.channels\.can0\.reply_id.*2047"):
        load_can_config(robot, path)


def test_error_frames_decode_their_classes_as_error_h_defines_them():
    err = ce.decode_error_frame(
        ce.CAN_ERR_FLAG | ce.CAN_ERR_CRTL | ce.CAN_ERR_ACK,
        bytes([0, ce.CAN_ERR_CRTL_TX_WARNING, 0, 0, 0, 0, 97, 3]),
    )
    assert err.names() == ["controller problem", "no ACK on transmission"]
    assert err.warning and not err.bus_off and not err.error_passive
    assert (err.tx_errors, err.rx_errors) == (97, 3)
    assert "tx error warning" in err.describe()
    assert ce.decode_error_frame(ce.CAN_ERR_RESTARTED, b"").names() == ["controller restarted"]
    assert ce.decode_error_frame(ce.CAN_ERR_LOSTARB, bytes(8)).names() == ["lost arbitration"]


def test_a_huge_finite_target_is_refused_naming_the_joint_without_overflow(rig, robot):
    import warnings

    driver, buses = rig
    targets = driver.last_target
    targets[robot.index("LF_knee")] = 1e200
    before = sum(bus.frames_received for bus in buses.values())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(TargetError, match=r"LF_knee = 1e\+200 rad.*\[0, 2\.3\]"):
            driver.write_targets(targets)
    assert sum(bus.frames_received for bus in buses.values()) == before
    assert driver.state is DriverState.ENABLED


@settings(max_examples=300, deadline=None)
@given(
    can_id=st.integers(0, 0xFFFFFFFF),
    data=st.binary(max_size=8),
)
def test_any_error_frame_decodes_and_bus_off_is_exactly_its_class_bit(can_id, data):
    err = ce.decode_error_frame(can_id, data)
    assert err.bus_off == bool(can_id & ce.CAN_ERR_BUSOFF)
    assert err.classes == can_id & ce.CAN_ERR_MASK
    assert isinstance(err.describe(), str) and err.describe()
