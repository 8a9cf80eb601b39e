"""The source interface: newest sample per body, trunk offset, registry, lifecycle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.rotations import quat_from_axis_angle
from offboard.mocap.base import (
    MocapSample,
    PushConfig,
    PushSource,
    TrunkOffset,
    make_source,
    make_source_from_mapping,
)
from typedconfig import ConfigError


def sample(body: str = "salamander", t: float = 1.0, pos=(1.0, 2.0, 0.1), yaw: float = 0.0):
    q = quat_from_axis_angle("z", yaw)
    return MocapSample(body, t, t + 0.01, np.array(pos, dtype=float), q)


def test_latest_is_none_before_any_sample():
    with PushSource() as src:
        assert src.latest() is None


def test_latest_keeps_the_newest_sample_per_body():
    with PushSource() as src:
        src.push(sample(t=1.0))
        src.push(sample(t=2.0))
        src.push(sample("box", t=1.5))
        assert src.latest().t_capture == 2.0
        assert src.latest("box").t_capture == 1.5
        assert src.bodies() == ("box", "salamander")


def test_push_before_start_is_ignored():
    src = PushSource()
    src.push(sample())
    assert src.latest() is None


def test_non_finite_pose_is_stored_as_untracked_and_counted():
    with PushSource() as src:
        src.push(sample(pos=(math.nan, 0.0, 0.0)))
        s = src.latest()
        assert not s.tracked
        assert src.counters().dropouts == 1


def test_trunk_offset_moves_the_robot_body_into_the_trunk_frame():
    # Trunk 0.1 m ahead of the rigid body along the body x axis, body yawed by 90 degrees.
    offset = TrunkOffset(translation=[0.1, 0.0, 0.0], quaternion=[1.0, 0.0, 0.0, 0.0])
    with PushSource(PushConfig(trunk_offset=offset)) as src:
        src.push(sample(pos=(1.0, 2.0, 0.0), yaw=math.pi / 2))
        src.push(sample("box", pos=(1.0, 2.0, 0.0), yaw=math.pi / 2))
        np.testing.assert_allclose(src.latest().position, [1.0, 2.1, 0.0], atol=1e-12)
        np.testing.assert_allclose(src.latest("box").position, [1.0, 2.0, 0.0])


def test_trunk_offset_rotation_adds_to_the_body_yaw():
    q = quat_from_axis_angle("z", 0.2).tolist()
    with PushSource(PushConfig(trunk_offset=TrunkOffset(quaternion=q))) as src:
        src.push(sample(yaw=0.5))
        assert src.latest().yaw == pytest.approx(0.7)


def test_trunk_offset_with_non_unit_quaternion_is_a_config_error():
    with pytest.raises(ConfigError, match="unit norm"):
        make_source("push", trunk_offset={"quaternion": [1.0, 1.0, 0.0, 0.0]})


def test_unknown_source_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"known mocap sources: .*motioncapture.*qualisys"):
        make_source("optitrak")


def test_unknown_config_key_names_the_key_and_the_allowed_ones():
    with pytest.raises(ConfigError, match=r"mocap\.qualisys\.hots: unknown key; allowed keys:"):
        make_source("qualisys", config_source="lab.yaml", hots="10.0.0.5")


def test_out_of_range_port_names_the_range():
    with pytest.raises(ConfigError, match=r"allowed \[1, 65535\]"):
        make_source("qualisys", port=70000)


def test_mapping_form_selects_the_source_section():
    src = make_source_from_mapping({"source": "push", "push": {"body": "rb1"}}, "lab.yaml")
    assert isinstance(src, PushSource)
    assert src.body == "rb1"


def test_stop_is_idempotent_and_start_after_stop_works():
    src = PushSource()
    src.start()
    src.stop()
    src.stop()
    src.start()
    src.push(sample())
    assert src.latest() is not None
    src.stop()


def test_listeners_see_every_stored_sample():
    seen = []
    with PushSource() as src:
        src.add_listener(seen.append)
        src.push(sample(t=1.0))
        src.push(sample(t=2.0))
    assert [s.t_capture for s in seen] == [1.0, 2.0]
