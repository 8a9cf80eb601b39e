"""The report's tables: seed x path with spread and verdicts, robustness, fair comparison, bars."""

from __future__ import annotations

import pytest

from offboard.fair_comparison import StrideMatch
from offboard.results_tables import (
    Floor,
    beats,
    cell,
    fair_table,
    parse_seed_file,
    passes_bar,
    robustness_table,
    seed_table,
    seed_verdicts,
    straight_bar,
)


def run(rms_cm=2.0, max_cm=5.0, time_s=30.0, completed=True, mean_cm=0.0, reason="completed"):
    return {
        "completed": completed,
        "reason": reason if not completed else "completed",
        "rms_cross_track_m": rms_cm / 100,
        "max_cross_track_m": max_cm / 100,
        "mean_cross_track_m": mean_cm / 100,
        "duration_s": time_s,
        "path_length_m": 3.0,
        "cycle_rms_cross_track_m": rms_cm / 200,
    }


def test_seed_files_are_named_algorithm_dash_s_seed() -> None:
    assert parse_seed_file("sac-ic-s3.onnx") == ("sac-ic", 3)
    assert parse_seed_file("sac-s0.onnx") == ("sac", 0)
    assert parse_seed_file("sac-ic.onnx") is None
    assert parse_seed_file("ppo-s1.onnx") is None


@pytest.mark.parametrize(
    ("r", "ok"),
    [
        (run(4.0, 10.0), True),
        (run(4.01, 5.0), False),
        (run(2.0, 10.1), False),
        (run(1.0, 2.0, completed=False, reason="corridor"), False),
    ],
)
def test_the_bar_is_completed_with_rms_at_most_4_cm_and_max_at_most_10_cm(r, ok) -> None:
    assert passes_bar(r) is ok


def test_a_cell_shows_rms_max_and_time_and_marks_incomplete_runs_and_misses() -> None:
    assert cell(run(2.345, 6.06, 28.12)) == "2.35 / 6.1, 28.1 s"
    assert cell(run(5.0, 6.0, 28.0)) == "5.00 / 6.0, 28.0 s ✗"
    assert cell(run(1.0, 2.0, 9.0, completed=False, reason="corridor")).startswith("**corridor** ")


def test_a_seed_passes_only_when_it_meets_the_bar_on_every_path() -> None:
    runs = {(0, "a"): run(), (0, "b"): run(), (1, "a"): run(), (1, "b"): run(9.0)}
    assert seed_verdicts(runs, [0, 1], ["a", "b"]) == {0: True, 1: False}


def test_the_seed_table_has_a_row_per_path_with_the_mean_and_range_over_seeds() -> None:
    runs = {(0, "a"): run(2.0, 4.0, 20.0), (3, "a"): run(4.0, 8.0, 40.0)}
    lines = seed_table("sac-ic", runs, [0, 3], ["a"], shipped=3)
    assert lines[0].startswith("| sac-ic: path | s0 | s3 (shipped) | completed |")
    row = lines[2]
    assert "| 2/2 | 3.00 (2.00-4.00) | 6.0 (4.0-8.0) | 30.0 (20.0-40.0) |" in row
    assert lines[3].startswith("| **passes the bar on every path** | yes | yes |")
    assert "sac-ic: 2 of 2 seed(s) pass the bar on every path." in lines


def test_every_row_of_the_seed_table_has_as_many_cells_as_its_header() -> None:
    runs = {(s, p): run() for s in (0, 1, 2) for p in ("a", "b")}
    table = [
        line for line in seed_table("sac", runs, [0, 1, 2], ["a", "b"]) if line.startswith("|")
    ]
    assert len({line.count("|") for line in table}) == 1


def test_the_robustness_table_has_a_row_per_perturbation_and_the_first_controllers_verdict() -> (
    None
):
    runs = {
        ("nominal", "sac-ic"): run(),
        ("nominal", "pi"): run(),
        ("latency", "sac-ic"): run(12.0, 30.0),
        ("latency", "pi"): run(),
    }
    lines = robustness_table(["nominal", "latency"], ["sac-ic", "pi"], runs)
    assert lines[0] == "| perturbation | sac-ic | pi | sac-ic within the bar |"
    assert lines[2].endswith("| yes |")
    assert lines[3].startswith("| latency | 12.00 / 30.0, 30.0 s ✗ |")
    assert lines[3].endswith("| **no** |")


@pytest.mark.parametrize(
    ("ref", "other", "verdict"),
    [
        (run(2.0, time_s=30.0), run(3.0, time_s=30.0), "yes"),
        (run(2.0, time_s=31.0), run(3.0, time_s=30.0), "yes"),  # within 5 %
        (run(2.0, time_s=40.0), run(3.0, time_s=30.0), "no (slower)"),
        (run(3.0, time_s=20.0), run(2.0, time_s=30.0), "no (higher RMS)"),
        (run(2.0, completed=False), run(3.0), "no (incomplete)"),
        (run(2.0), run(1.0, completed=False), "yes (the other did not complete)"),
    ],
)
def test_the_reference_beats_a_run_with_lower_rms_at_equal_or_shorter_time(
    ref, other, verdict
) -> None:
    assert beats(ref, other) == verdict


def test_the_fair_table_shows_raw_and_cycle_rms_and_the_stride_search() -> None:
    miss = StrideMatch(0.08, 50.2, 28.1, False, ((0.06, 54.0), (0.08, 50.2)))
    runs = {"sac-ic": run(2.4, time_s=28.1), "pi": run(2.1, time_s=54.0)}
    runs["pi@sac-ic-speed"] = run(2.2, time_s=50.2)
    lines = fair_table(runs, {"pi@sac-ic-speed": miss})
    assert lines[2].startswith("| sac-ic | yes | 28.1 | 2.40 | 1.20 | 5.0 |")
    assert lines[3].endswith("| no (higher RMS) |")
    assert "stride 80 mm: 50.2 s for 28.1 s (+78.6 %), **not matched** (closest shown)" in lines[4]


def test_the_fair_table_says_whether_the_reference_beats_every_other_run() -> None:
    runs = {"sac-ic": run(2.0, time_s=28.0), "pi": run(2.1, time_s=54.0), "sac": run(2.5)}
    assert "than every other run: **yes** (2 of 2)." in fair_table(runs, {})[-2]
    runs["pure-pursuit"] = run(1.0, time_s=40.0)
    assert "than every other run: **no** (2 of 3)." in fair_table(runs, {})[-2]


def test_the_straight_bar_divides_by_the_first_floor_matched_in_speed() -> None:
    floors = [Floor("equal strides", 0.081, 0.106, 0.0204), Floor("own gait", 0.104, 0.106, 0.0229)]
    lines = straight_bar(run(2.45, mean_cm=-0.61), floors)
    assert lines[0] == "- |mean| 0.61 cm against the bar 0.3 cm: **fails**"
    assert "= 1.07 against the bar 1.15: **passes**" in lines[1]
    assert "(own gait)" in lines[1]


def test_the_straight_bar_is_undetermined_without_a_floor_at_the_speed() -> None:
    lines = straight_bar(run(2.0, mean_cm=0.1), [Floor("equal strides", 0.081, 0.106, 0.02)])
    assert lines[0].endswith("**passes**")
    assert "**undetermined**" in lines[1]
