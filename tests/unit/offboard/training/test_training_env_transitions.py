"""SalamanderPathEnv's transitions and physics for fixed seeds equal a stored recording bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.locomotion import kernel
from onboard.locomotion.controller import KERNEL_ENV
from tests.unit.offboard.training.env_recording import RECORDING, SCENARIOS, record

KERNELS = [
    "python",
    pytest.param(
        "compiled",
        marks=pytest.mark.skipif(not kernel.AVAILABLE, reason="the compiled kernel needs numba"),
    ),
]


@pytest.fixture(scope="module")
def recording():
    with np.load(RECORDING) as stored:
        return dict(stored)


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
@pytest.mark.parametrize("kernel_name", KERNELS)
def test_env_steps_reproduce_the_recorded_transitions_bit_for_bit(
    recording, scenario, kernel_name, monkeypatch
):
    monkeypatch.setenv(KERNEL_ENV, kernel_name)
    got = record(scenario)
    for name, value in got.items():
        want = recording[f"{kernel_name}/{scenario}/{name}"]
        np.testing.assert_array_equal(value, want, err_msg=f"{scenario}: {name} differs")
