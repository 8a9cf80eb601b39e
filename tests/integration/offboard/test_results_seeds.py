"""The seed section runs every seed policy of a folder on every path and tabulates them."""

from __future__ import annotations

import shutil
from pathlib import Path

from offboard.path_generator import ValidationScenario
from offboard.results import ROOT, seed_report
from offboard.simulated_config import load_simulated_config


def _short_path(folder: Path) -> ValidationScenario:
    f = folder / "short.csv"
    f.write_text("x,y\n" + "".join(f"{0.1 * i:.1f},0.0\n" for i in range(6)))
    return ValidationScenario("short", str(f), 0.0, 0.0)


def test_every_seed_policy_of_a_folder_gets_a_column_and_the_shipped_one_is_marked(tmp_path):
    seeds = tmp_path / "seeds"
    seeds.mkdir()
    shutil.copy(ROOT / "policies" / "sac-ic.onnx", seeds / "sac-ic-s0.onnx")
    shutil.copy(ROOT / "policies" / "sac.onnx", seeds / "sac-s2.onnx")
    lines = seed_report(seeds, [_short_path(tmp_path)], load_simulated_config())
    assert "### sac-ic" in lines and "### sac" in lines
    assert any(line.startswith("| sac-ic: path | s0 (shipped) |") for line in lines)
    assert any(line.startswith("| sac: path | s2 (shipped) |") for line in lines)
    rows = [line for line in lines if line.startswith("| short |")]
    assert len(rows) == 2 and all("| 1/1 |" in r for r in rows)
    assert any(line.startswith("sac-ic: ") and "of 1 seed(s) pass" in line for line in lines)


def test_a_folder_without_seed_policies_says_so(tmp_path):
    lines = seed_report(tmp_path, [_short_path(tmp_path)], load_simulated_config())
    assert any(line.startswith("No seed policies found in") for line in lines)
