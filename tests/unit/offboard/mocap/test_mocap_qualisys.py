"""The Qualisys source against a fake QTM real-time server on loopback."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from hal.errors import DriverIOError
from hal.rotations import quat_from_axis_angle
from offboard.mocap.base import UnknownBodyError, make_source
from offboard.mocap.fake_qtm_server import FakeQtmServer, parameters_xml
from offboard.mocap.qualisys import QualisysConfig, QualisysSource, body_names

ROBOT_Q = quat_from_axis_angle("z", 0.6)


@pytest.fixture
def server():
    with FakeQtmServer(["wand", "salamander", "box"], rate_hz=200.0) as srv:
        srv.set_pose("salamander", [1.5, -0.5, 0.08], ROBOT_Q)
        srv.set_pose("box", [3.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
        yield srv


def source(server: FakeQtmServer, **cfg) -> QualisysSource:
    return make_source("qualisys", host="127.0.0.1", port=server.port, **cfg)


def test_body_names_come_from_the_6dof_parameters_not_from_meshes():
    assert body_names(parameters_xml(["a", "b c"])) == ["a", "b c"]


def test_configured_body_pose_is_read_in_metres(server):
    with source(server, body="salamander") as src:
        s = src.wait_for_sample()
    assert s.tracked
    np.testing.assert_allclose(s.position, [1.5, -0.5, 0.08], atol=1e-6)
    assert s.yaw == pytest.approx(0.6, abs=1e-6)


def test_body_is_picked_by_name_whatever_its_index(server):
    with source(server, body="box") as src:
        s = src.wait_for_sample()
        assert src.available_bodies == ("wand", "salamander", "box")
    np.testing.assert_allclose(s.position, [3.0, 0.0, 0.0], atol=1e-6)


def test_euler_component_gives_the_same_pose(server):
    with source(server, body="salamander", component="6deuler") as src:
        s = src.wait_for_sample()
    np.testing.assert_allclose(s.position, [1.5, -0.5, 0.08], atol=1e-6)
    assert s.yaw == pytest.approx(0.6, abs=1e-5)


def test_capture_time_is_the_qtm_timestamp_in_seconds(server):
    with source(server) as src:
        first = src.wait_for_sample()
        later = src.wait_for_sample(predicate=lambda s: s.t_capture > first.t_capture + 0.02)
    sent = {ts for _frame, ts in server.sent}
    assert round(first.t_capture * 1e6) in sent
    assert round(later.t_capture * 1e6) in sent
    assert later.t_receive > first.t_receive


def test_untracked_body_is_a_dropout(server):
    with source(server) as src:
        src.wait_for_sample(predicate=lambda s: s.tracked)
        server.set_untracked("salamander")
        s = src.wait_for_sample(predicate=lambda s: not s.tracked)
        assert s is not None
        assert np.all(np.isnan(s.position))
        assert src.counters().dropouts >= 1
        server.set_pose("salamander", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
        assert src.wait_for_sample(predicate=lambda s: s.tracked) is not None


def test_missing_body_name_lists_the_available_bodies(server):
    src = source(server, body="salamandre")
    with pytest.raises(UnknownBodyError, match="'wand', 'salamander', 'box'"):
        src.start()
    assert not src.running


def test_connect_failure_names_host_and_port(closed_port):
    src = QualisysSource(QualisysConfig(host="127.0.0.1", port=closed_port, timeout_s=2.0))
    with pytest.raises(DriverIOError, match=f"127.0.0.1:{closed_port}.*22223"):
        src.start()


def test_refused_protocol_version_is_a_connect_failure():
    with FakeQtmServer(["salamander"], refuse_version=True) as srv:
        src = source(srv)
        with pytest.raises(DriverIOError, match="could not connect"):
            src.start()


def test_server_going_away_is_reported_as_the_source_error(server):
    src = source(server)
    src.start()
    try:
        src.wait_for_sample()
        server.stop()
        src.wait_for_sample(predicate=lambda s: False, timeout=5.0)
        assert isinstance(src.error, DriverIOError)
    finally:
        src.stop()


def test_stop_sends_stream_stop_and_is_idempotent(server):
    src = source(server)
    src.start()
    src.wait_for_sample()
    src.stop()
    src.stop()
    # The server's thread reads the command after stop() returns: wait for it, within reason.
    deadline = time.monotonic() + 5.0
    while "streamframes stop" not in server.commands and time.monotonic() < deadline:
        time.sleep(0.01)
    assert "streamframes stop" in server.commands
    assert math.isfinite(src.latest().t_capture)
