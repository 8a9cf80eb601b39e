"""A lockstep run starts like the robot's: standing, its mocap streaming, then the first step."""

from dataclasses import replace

import pytest

from offboard.evaluation import evaluate
from offboard.simulated_config import SimStartConfig, load_simulated_config


def _run(stand_s: float):
    cfg = load_simulated_config()
    cfg = replace(cfg, sim_start=SimStartConfig(stand_s=stand_s))
    return evaluate("straight", "pi", cfg, seconds_max=3.0)


@pytest.mark.parametrize("stand_s", [0.0, 1.5])
def test_the_duration_and_the_time_limit_count_from_the_first_step(stand_s: float):
    res = _run(stand_s)
    assert res.metrics.duration_s == pytest.approx(3.0, abs=0.11)
    assert res.metrics.reason == "timeout"


def test_the_robot_stands_still_before_the_first_step():
    standing, at_once = _run(1.5), _run(0.0)
    # the same commands from the first step on: the stand only delays them
    assert len(standing.commands) == len(at_once.commands)
    # standing, the trunk stays where the keyframe put it on the path
    assert abs(standing.xy[0][0] - at_once.xy[0][0]) < 0.01


def test_eval_json_says_how_long_the_robot_stood():
    assert _run(1.5).summary()["stand_s"] == pytest.approx(1.5)
