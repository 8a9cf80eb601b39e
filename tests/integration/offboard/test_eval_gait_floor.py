"""`salamander eval --gait-floor`: the run's own gait replayed open loop, and the run's RMS over
that gait's sway (the straight-path bar of docs/results.md)."""

from __future__ import annotations

import json

import pytest

from salamander.cli import main


@pytest.fixture(scope="module")
def report():
    import contextlib
    import io

    out = io.StringIO()
    argv = ["eval", "--path", "straight", "--controller", "pure-pursuit", "--seconds-max", "12"]
    with contextlib.redirect_stdout(out):
        main([*argv, "--gait-floor", "--json"])
    return json.loads(out.getvalue())


def test_the_json_gives_the_gait_floor_and_the_ratio_of_the_run_to_it(report):
    assert 0.005 < report["gait_floor_rms_m"] < 0.05
    assert report["floor_ratio"] == pytest.approx(
        report["rms_cross_track_m"] / report["gait_floor_rms_m"]
    )


def test_a_steady_gait_replayed_open_loop_walks_at_the_runs_speed(report):
    # Pure pursuit on the path walks equal strides: its replay is the same walk without feedback.
    assert report["gait_floor_speed_mps"] == pytest.approx(report["speed_mps"], rel=0.1)


def test_without_the_flag_there_is_no_floor(capsys):
    argv = ["eval", "--path", "straight", "--controller", "pure-pursuit", "--seconds-max", "1"]
    main([*argv, "--json"])
    assert "floor_ratio" not in json.loads(capsys.readouterr().out)


def test_a_run_too_short_to_replay_its_gait_exits_2_naming_the_flag(capsys):
    argv = ["eval", "--path", "straight", "--controller", "pi", "--seconds-max", "2"]
    assert main([*argv, "--gait-floor", "--json"]) == 2
    err = capsys.readouterr().err
    assert "--gait-floor" in err and "the run lasted 2.0 s" in err
