"""The mocap mock's frames: captured several at once or one by one, the same frames and draws."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hal.types import Pose
from simulation import mocap_stream
from simulation.mocap_stream import MocapMock, SimMocapConfig

CONFIGS = {
    "perfect": SimMocapConfig(),
    "noisy, delayed": SimMocapConfig(noise_m=0.002, latency_s=0.013, world_x_m=1.0),
    "dropouts and yaw noise": SimMocapConfig(noise_m=0.001, noise_rad=0.01, dropout_prob=0.2),
    "every tick, long latency": SimMocapConfig(rate_hz=400.0, latency_s=0.4),
}
TICK = 0.005


@pytest.fixture(autouse=True, params=["numpy", "compiled"])
def capture_path(request, monkeypatch):
    """Every test runs on the numpy capture path and on the compiled one (if numba is here)."""
    if request.param == "numpy":
        monkeypatch.setattr(mocap_stream, "_kernels", False)
    elif not mocap_stream._compiled():
        pytest.skip("the compiled capture needs numba")
    return request.param


def poses(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1)
    t = np.arange(1, n + 1) * TICK
    q = rng.normal(size=(n, 4))
    return t, rng.normal(size=(n, 3)), q / np.linalg.norm(q, axis=1, keepdims=True)


def row(f) -> tuple | None:
    if f is None:
        return None
    return (f.t_capture, f.t_receive, *f.position.tolist(), *f.quaternion.tolist(), f.tracked)


def frames(mock: MocapMock, t: float) -> list[tuple]:
    return [row(f) for f in mock.ready(t)]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_frames_captured_per_period_equal_frames_captured_per_tick(name) -> None:
    cfg = CONFIGS[name]
    one, many = MocapMock(cfg, np.random.default_rng(3)), MocapMock(cfg, np.random.default_rng(3))
    t, pos, quat = poses(400)
    got, want = [], []
    for lo in range(0, 400, 20):
        for k in range(lo, lo + 20):
            one.capture(float(t[k]), Pose(float(t[k]), pos[k], quat[k]))
        due = many.due_at(t[lo : lo + 20])
        rows = lo + np.flatnonzero(due)
        many.capture_frames(t[rows], pos[rows], quat[rows])
        want += frames(one, float(t[lo + 19]))
        got += frames(many, float(t[lo + 19]))
    assert len(want) > 50
    assert got == want


def test_due_at_says_which_ticks_capture_without_taking_a_frame() -> None:
    mock = MocapMock(SimMocapConfig(rate_hz=100.0), np.random.default_rng(0))
    t = np.arange(1, 9) * TICK
    assert mock.due_at(t).tolist() == [True, True, False, True, False, True, False, True]
    assert mock.due_at(t).tolist() == mock.due_at(t).tolist()
    assert mock.ready(1.0) == []


def test_newest_hands_out_the_last_delivered_frame_and_drops_the_older_ones() -> None:
    mock = MocapMock(SimMocapConfig(latency_s=0.01), np.random.default_rng(0))
    for k in range(6):
        mock.capture(k * 0.01, Pose(k * 0.01, np.array([k, 0.0, 0.0]), np.array([1.0, 0, 0, 0])))
    frame = mock.newest(0.035)
    assert frame is not None
    assert frame.t_capture == pytest.approx(0.02)
    assert frame.position[0] == 2.0
    assert [f.t_capture for f in mock.ready(1.0)] == pytest.approx([0.03, 0.04, 0.05])
    assert mock.newest(1.0) is None


def test_frames_nobody_collects_are_all_kept_in_order() -> None:
    cfg = SimMocapConfig(rate_hz=200.0, noise_m=0.001)
    one, many = MocapMock(cfg, np.random.default_rng(2)), MocapMock(cfg, np.random.default_rng(2))
    t, pos, quat = poses(300)
    for k in range(300):
        one.capture_arrays(float(t[k]), pos[k], quat[k])
    for lo in range(0, 300, 20):
        many.capture_frames(t[lo : lo + 20], pos[lo : lo + 20], quat[lo : lo + 20])
    got, want = frames(many, 10.0), frames(one, 10.0)
    assert len(got) == 300
    assert got == want


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_frames_captured_with_rotation_matrices_equal_frames_captured_with_quaternions(
    name,
) -> None:
    cfg = CONFIGS[name]
    by_quat = MocapMock(cfg, np.random.default_rng(4))
    by_mat = MocapMock(cfg, np.random.default_rng(4))
    t, pos, _ = poses(400)
    mats = np.random.default_rng(5).normal(size=(400, 9))
    quats = np.empty((400, 4))
    for k in range(400):
        mujoco.mju_mat2Quat(quats[k], mats[k])
    got, want = [], []
    for lo in range(0, 400, 20):
        rows = slice(lo, lo + 20)
        by_quat.capture_frames(t[rows], pos[rows], quats[rows])
        by_mat.capture_matrices(t[rows], pos[rows], mats[rows])
        if lo % 40:  # some periods hand out the newest frame only, dropping the older ones
            got += [row(by_mat.newest(float(t[lo + 19])))]
            want += [row(by_quat.newest(float(t[lo + 19])))]
        want += frames(by_quat, float(t[lo + 19]))
        got += frames(by_mat, float(t[lo + 19]))
    assert len(want) > 50
    assert got == want
