"""`salamander walk` on the real MuJoCo simulation: straight walking and turning."""

from __future__ import annotations

import contextlib
import functools
import io
import json

import pytest

from salamander.cli import main
from tests.cli import salamander


@functools.cache
def walked(*flags: str) -> dict:
    """`salamander walk --json FLAGS`, run once per set of flags (walks are deterministic)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["walk", "--json", *flags]) == 0
    return json.loads(buf.getvalue())


@pytest.fixture(scope="module")
def default_walk() -> dict:
    out = salamander("walk", "--seconds", "30", "--json")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_default_walk_is_fast_straight_and_statically_stable(default_walk: dict) -> None:
    m = default_walk
    assert not m["fell"]
    assert m["speed_mps"] >= 0.05
    assert abs(m["lateral_m"]) <= 0.05 * m["distance_m"]
    assert abs(m["yaw_rad"]) <= 0.1
    assert m["com_in_support"] >= 0.95
    assert m["clamped"] == 0


def test_longer_left_strides_turn_the_robot_right() -> None:
    m = walked("--left", "0.07", "--right", "0.05", "--seconds", "15")
    assert m["yaw_rad"] < -0.1


def test_longer_right_strides_turn_the_robot_left() -> None:
    m = walked("--left", "0.05", "--right", "0.07", "--seconds", "15")
    assert m["yaw_rad"] > 0.1


def test_a_larger_stride_difference_turns_on_a_smaller_radius() -> None:
    small = walked("--left", "0.07", "--right", "0.05", "--seconds", "15")
    large = walked("--left", "0.08", "--right", "0.03", "--seconds", "15")
    assert large["turn_radius_m"] < small["turn_radius_m"]


def test_a_spine_offset_alone_turns_the_robot() -> None:
    plus = walked("--spine", "0.15", "--seconds", "15")
    minus = walked("--spine", "-0.15", "--seconds", "15")
    # A positive offset bends every spine joint left (+z), which turns this robot right.
    assert plus["yaw_rad"] < -0.1 and minus["yaw_rad"] > 0.1


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--seconds", "-1"], "--seconds = -1 is out of range"),
        (["--seconds", "nan"], "--seconds must be finite"),
        (["--left", "0.5"], "--left = 0.5 m is out of range; allowed [-0.08, 0.08] m"),
        (["--spine", "1.0"], "--spine = 1 rad is out of range"),
        (["--rate", "five"], "--rate must be a number"),
    ],
)
def test_bad_flags_are_refused_with_a_clear_message(flags: list[str], message: str) -> None:
    out = salamander("walk", *flags)
    assert out.returncode == 2
    assert message in out.stderr
