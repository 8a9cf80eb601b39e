"""The ``sim`` mocap source over real zenoh on loopback, and the demo's child-process handling."""

from __future__ import annotations

import math
import time

import pytest

from offboard.mocap.base import source_class
from offboard.mocap.zenoh_stream import SimSource, SimSourceConfig
from salamander.commands.onboard import READY_LINE
from simulation.processes import Child, free_port
from wire.link import Link, LinkConfig
from wire.protocol import MocapPose, Sender, mocap_key


@pytest.fixture
def publisher():
    """A zenoh session listening on a free loopback port, publishing on the trunk mocap key."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    with Link(LinkConfig(listen=[ep])) as link:
        yield ep, link.publisher(mocap_key("simtest", "trunk"))


def _wait(pred, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_the_sim_source_is_registered() -> None:
    assert source_class("sim") is SimSource


def test_the_sim_source_turns_mocap_messages_into_samples(publisher) -> None:
    ep, put = publisher
    sender = Sender()
    with SimSource(SimSourceConfig(robot_id="simtest", connect=[ep])) as source:
        capture_ns = time.time_ns()
        msg = MocapPose(
            "trunk", (1.0, 2.0, 0.1), (math.cos(0.25), 0.0, 0.0, math.sin(0.25)), capture_ns
        )
        assert _wait(
            lambda: (put(sender.seal(msg, time.time_ns())), source.latest())[1] is not None
        )
        s = source.latest()
    assert s.position.tolist() == [1.0, 2.0, 0.1]
    assert s.yaw == pytest.approx(0.5)
    assert s.t_capture == pytest.approx(capture_ns / 1e9)


def test_the_sim_source_counts_and_drops_invalid_messages(publisher) -> None:
    ep, put = publisher
    with SimSource(SimSourceConfig(robot_id="simtest", connect=[ep])) as source:
        assert _wait(lambda: (put(b"garbage"), source.counters().malformed)[1] > 0)
        assert source.latest() is None


def test_an_untracked_frame_becomes_an_untracked_sample(publisher) -> None:
    ep, put = publisher
    sender = Sender()
    with SimSource(SimSourceConfig(robot_id="simtest", connect=[ep])) as source:
        msg = MocapPose("trunk", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), time.time_ns(), False)
        assert _wait(
            lambda: (put(sender.seal(msg, time.time_ns())), source.latest())[1] is not None
        )
        assert source.latest().tracked is False
        assert source.counters().dropouts >= 1


def test_a_child_that_dies_before_ready_is_reported_with_its_stderr() -> None:
    child = Child("onboard", ["onboard", "--config", "/nonexistent/onboard.yaml"])
    try:
        assert child.wait_for_line(READY_LINE, 60.0) is False
        assert "/nonexistent/onboard.yaml" in child.stderr_tail()
    finally:
        status = child.stop(timeout=5.0)
    assert status == 2
