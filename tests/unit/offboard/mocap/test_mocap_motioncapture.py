"""The libmotioncapture source: the mock backend, and a connect that would block for ever."""

from __future__ import annotations

import numpy as np
import pytest

from hal.errors import DriverIOError, DriverTimeoutError
from offboard.mocap.base import make_source

MOCK_BODIES = "salamander(1.0,2.0,0.1,0.9553365,0,0,0.2955202);box(0,0,0,1,0,0,0)"


def mock_source(**cfg):
    options = {"rigid_bodies": MOCK_BODIES, "frequency": "200"}
    return make_source("motioncapture", system="mock", options=options, **cfg)


def test_mock_pose_is_read():
    with mock_source() as src:
        s = src.wait_for_sample()
        box = src.wait_for_sample("box")
    assert s.tracked
    np.testing.assert_allclose(s.position, [1.0, 2.0, 0.1], atol=1e-6)
    assert s.yaw == pytest.approx(0.6, abs=1e-5)
    np.testing.assert_allclose(box.position, [0.0, 0.0, 0.0])


def test_samples_are_stamped_with_the_receive_time():
    with mock_source() as src:
        s = src.wait_for_sample()
    assert s.t_capture == s.t_receive


def test_configured_body_absent_from_the_frames_is_untracked():
    with mock_source(body="robot") as src:
        s = src.wait_for_sample()
    assert s is not None
    assert not s.tracked


def test_numeric_options_must_be_strings_in_config():
    from typedconfig import ConfigError

    with pytest.raises(ConfigError, match=r"options.frequency: must be a string"):
        make_source("motioncapture", system="mock", options={"frequency": 100})


def test_connect_to_an_absent_server_times_out_instead_of_hanging(closed_port):
    src = make_source(
        "motioncapture", system="vicon", hostname=f"127.0.0.1:{closed_port}", connect_timeout_s=1.0
    )
    with pytest.raises(DriverTimeoutError, match=r"vicon at '127.0.0.1:.*within 1.0 s"):
        src.start()
    assert not src.running


def test_backend_connect_error_is_reported(closed_port):
    src = make_source(
        "motioncapture", system="qualisys", hostname="127.0.0.1", options={"port": str(closed_port)}
    )
    with pytest.raises(DriverIOError, match=r"could not connect to qualisys.*Error connecting QTM"):
        src.start()
