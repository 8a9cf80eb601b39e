"""Calibration mapping motor = direction * joint + offset."""

from __future__ import annotations

import numpy as np
import pytest

from hal.drivers.joint_map import JointMap
from typedconfig import ConfigError

NAMES = ("a", "b", "c")


def test_default_is_identity():
    m = JointMap(NAMES)
    q = np.array([0.1, -0.2, 0.3])
    assert np.array_equal(m.to_motor(q), q)


def test_direction_and_offset_apply_per_joint_and_invert():
    m = JointMap(NAMES, {"b": {"direction": -1, "offset": 0.5}})
    q = np.array([0.1, -0.2, 0.3])
    assert np.allclose(m.to_motor(q), [0.1, 0.7, 0.3])
    assert np.allclose(m.to_joint(m.to_motor(q)), q)
    assert np.allclose(m.velocity_to_joint(np.ones(3)), [1, -1, 1])


def test_unknown_joint_is_a_config_error():
    with pytest.raises(ConfigError, match="'z'"):
        JointMap(NAMES, {"z": {"offset": 0.1}})


def test_direction_other_than_plus_minus_one_is_refused():
    with pytest.raises(ConfigError, match=r"b\.direction"):
        JointMap(NAMES, {"b": {"direction": 2}})
