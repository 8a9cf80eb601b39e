"""SalamanderPathEnv's transitions and physics for fixed seeds equal a stored recording.

Counts, flags and indices must be equal; floating-point fields equal to 1e-9 (float64) or to a
few float32 units in the last place (the observation). The recording's own machine reproduces it
bit for bit, but another CPU need not: glibc's libm and OpenBLAS choose CPU-specific code at run
time (FMA, AVX-512), so the last bits of the physics and the reward differ from one CPU to the
next (up to 8e-15 after these 200 steps on an AMD EPYC against a recording made elsewhere). Any
change of a formula, of the order of the random draws or of the episode rules moves them by far
more than the tolerance.
"""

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

#: Absolute tolerance of float64 fields (m, rad, reward units): far below any modelling change.
FLOAT64_ATOL = 1e-9
#: Relative tolerance of float32 fields: a float64 difference in the last bit can round a
#: float32 one unit the other way (2**-23 ~ 1.2e-7).
FLOAT32_RTOL = 4 * 2.0**-23


def assert_reproduces(value: np.ndarray, want: np.ndarray, what: str) -> None:
    """``value`` equals the recorded ``want``: exactly unless floating point (then as above)."""
    assert value.shape == want.shape and value.dtype == want.dtype, what
    if value.dtype == np.float64:
        np.testing.assert_allclose(value, want, rtol=0.0, atol=FLOAT64_ATOL, err_msg=what)
    elif value.dtype == np.float32:
        np.testing.assert_allclose(value, want, rtol=FLOAT32_RTOL, atol=1e-30, err_msg=what)
    else:
        np.testing.assert_array_equal(value, want, err_msg=what)


@pytest.fixture(scope="module")
def recording():
    with np.load(RECORDING) as stored:
        return dict(stored)


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
@pytest.mark.parametrize("kernel_name", KERNELS)
def test_env_steps_reproduce_the_recorded_transitions(
    recording, scenario, kernel_name, monkeypatch
):
    monkeypatch.setenv(KERNEL_ENV, kernel_name)
    got = record(scenario)
    assert sorted(got) == sorted(
        k.split("/", 2)[2] for k in recording if k.startswith(f"{kernel_name}/{scenario}/")
    )
    for name, value in got.items():
        assert_reproduces(
            value, recording[f"{kernel_name}/{scenario}/{name}"], f"{scenario}: {name}"
        )


def test_a_changed_transition_is_caught() -> None:
    recorded = np.array([0.1, -0.2, 0.3])
    with pytest.raises(AssertionError):
        assert_reproduces(recorded + 1e-6, recorded, "a 1 um change")
    with pytest.raises(AssertionError):
        assert_reproduces(np.array([1, 2, 4]), np.array([1, 2, 3]), "an index")
    assert_reproduces(recorded + 8e-15, recorded, "another CPU's last bits")
