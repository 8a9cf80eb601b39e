"""`salamander eval --video` films the run offscreen (no display needed); `--viewer` without a
display is refused with a clear message (exit 2)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the video extra is part of .[all]")


def _headless_env() -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")
    }
    return env


def _eval(*flags: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "salamander",
            "eval",
            "--path",
            "sine",
            "--controller",
            "pi",
            *flags,
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env=env,
    )


@pytest.mark.slow
def test_eval_writes_a_playable_video_of_the_run(tmp_path: Path) -> None:
    video = tmp_path / "out.mp4"
    proc = _eval(
        "--seconds-max", "1.5", "--video", str(video), "--video-size", "160x120",
        "--video-fps", "10", "--json", env=_headless_env(),
    )  # fmt: skip
    assert proc.stdout, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    frames = imageio_ffmpeg.read_frames(str(video))
    meta = next(frames)
    decoded = [f for f in frames]
    assert tuple(meta["size"]) == (160, 120)
    assert all(len(f) == 160 * 120 * 3 for f in decoded)
    assert len(decoded) == out["video"]["frames"]
    # one frame per 1/10 s of simulated time, from t = 0 (the stand first) to the end of the run
    assert abs(len(decoded) - (out["stand_s"] + out["duration_s"]) * 10) <= 2
    assert meta["fps"] == pytest.approx(10.0)
    assert len({bytes(f) for f in decoded}) > 1  # the robot moves: frames differ


def test_viewer_without_a_display_exits_2_with_a_clear_message() -> None:
    proc = _eval("--viewer", env=_headless_env())
    assert proc.returncode == 2
    assert "--viewer needs a display" in proc.stderr
    assert "--video" in proc.stderr  # what to do instead
    assert proc.stdout == ""


def _demo(*flags: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "salamander", "demo", *flags],
        capture_output=True, text=True, timeout=600, check=False, env=env,
    )  # fmt: skip


def test_demo_viewer_without_a_display_exits_2_before_any_child_starts() -> None:
    proc = _demo("--viewer", env=_headless_env())
    assert proc.returncode == 2
    assert "--viewer needs a display" in proc.stderr
    assert "listening on" not in proc.stderr  # refused before the onboard started


@pytest.mark.hil
@pytest.mark.slow
def test_demo_films_its_run_from_the_log(tmp_path: Path) -> None:
    csv = tmp_path / "short.csv"
    csv.write_text("x,y\n0,0\n0.3,0\n")
    video = tmp_path / "demo.mp4"
    proc = _demo(
        "--path", str(csv), "--controller", "pi", "--json", "--video", str(video),
        "--video-size", "160x120", "--video-fps", "5", env=_headless_env(),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    frames = imageio_ffmpeg.read_frames(str(video))
    meta = next(frames)
    assert tuple(meta["size"]) == (160, 120)
    assert sum(1 for _ in frames) == out["video"]["frames"] > 5


def test_onboard_viewer_without_a_display_exits_2_naming_the_flag() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "salamander", "onboard", "--driver", "mujoco", "--viewer", "--seconds", "1"],
        capture_output=True, text=True, timeout=120, check=False, env=_headless_env(),
    )  # fmt: skip
    assert proc.returncode == 2
    assert "--viewer" in proc.stderr and "needs a display" in proc.stderr
