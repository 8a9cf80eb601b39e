"""The results report's steady-state table, read from a run's periodic evaluations."""

from __future__ import annotations

from offboard.results import training_offsets

HEADER = "timesteps,wall_s,path,completed,rms_cross_track_m,mean_cross_track_m\n"


def test_table_lists_the_last_straight_means_and_their_average_magnitude(tmp_path):
    rows = [f"{i * 2500},0,straight,True,0.02,{m}\n" for i, m in enumerate((0.05, -0.01, 0.02), 1)]
    rows.insert(1, "2500,0,sine,True,0.04,0.3\n")  # other paths are ignored
    (tmp_path / "sac-ic_eval.csv").write_text(HEADER + "".join(rows))
    lines = training_offsets(tmp_path, last=2)
    row = next(line for line in lines if line.startswith("| sac-ic"))
    assert row == "| sac-ic | 5000-7500 | -1.00 +2.00 | 1.50 | 2.00 |"
    assert not any(line.startswith("| sac |") for line in lines)  # no sac_eval.csv here


def test_shipped_eval_logs_give_both_policies_a_row():
    lines = training_offsets()
    assert any(line.startswith("| sac-ic |") for line in lines)
    assert any(line.startswith("| sac |") for line in lines)
