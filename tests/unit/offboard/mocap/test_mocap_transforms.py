"""Rotation helpers and the QTM 6D packet decoder, as properties over random rotations."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from qtm_rt.packet import QRTPacket

from hal.rotations import quat_from_matrix, quat_normalize, quat_to_matrix
from offboard.mocap.fake_qtm_server import COMPONENT_6D, COMPONENT_6D_EULER, FakeQtmServer
from offboard.mocap.qualisys import decode_6d

quaternions = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1
)
positions = st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3)


def same_rotation(a: np.ndarray, b: np.ndarray) -> bool:
    return abs(abs(float(np.dot(a, b))) - 1.0) < 1e-5


@settings(max_examples=300, deadline=None)
@given(quaternions)
def test_matrix_round_trip_gives_the_same_rotation(q):
    q = quat_normalize(np.array(q))
    assert same_rotation(quat_from_matrix(quat_to_matrix(q)), q)


@settings(max_examples=200, deadline=None)
@given(quaternions, positions, st.sampled_from(["6d", "6deuler"]))
def test_decoded_qtm_packet_matches_the_pose_put_in(q, p, component):
    q = quat_normalize(np.array(q))
    srv = FakeQtmServer(["a", "b"])
    srv.set_pose("a", p, q)
    srv.set_untracked("b")
    kind = COMPONENT_6D if component == "6d" else COMPONENT_6D_EULER
    raw = srv._data_packet([kind])
    decoded = decode_6d(QRTPacket(raw[8:]), component)
    assert decoded[1] is None
    position, quaternion = decoded[0]
    np.testing.assert_allclose(position, p, atol=1e-5)
    # float32 on the wire; Euler angles lose precision near pitch = ±90 degrees (gimbal lock).
    if component == "6d" or abs(quat_to_matrix(q)[0, 2]) < 0.99:
        assert abs(abs(float(np.dot(quaternion, q))) - 1.0) < 1e-4
    assert math.isclose(float(np.linalg.norm(quaternion)), 1.0, abs_tol=1e-9)
