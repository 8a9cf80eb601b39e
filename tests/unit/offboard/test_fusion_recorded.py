"""PoseFusion on fixed-seed imperfect mocap streams equals a stored recording bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from tests.unit.offboard.fusion_recording import RECORDING, SCENARIOS, record


@pytest.fixture(scope="module")
def recording():
    with np.load(RECORDING) as stored:
        return dict(stored)


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_fused_poses_and_counters_reproduce_the_recording_bit_for_bit(recording, scenario):
    for name, value in record(scenario).items():
        np.testing.assert_array_equal(
            value, recording[f"{scenario}/{name}"], err_msg=f"{scenario}: {name} differs"
        )
