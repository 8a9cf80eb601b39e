"""One `salamander demo --log` run shared by the log tests (Foxglove schemas, replay)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def demo_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The onboard's and the offboard's MCAP files of a demo on a 0.3 m straight path."""
    tmp = tmp_path_factory.mktemp("demo-logs")
    csv = tmp / "short.csv"
    csv.write_text("x,y\n0,0\n0.3,0\n")
    log_dir = tmp / "logs"
    proc = subprocess.run(
        [sys.executable, "-m", "salamander", "demo", "--path", str(csv), "--controller", "pi",
         "--json", "--log", str(log_dir)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {p.name.split("-")[0]: p for p in log_dir.glob("*.mcap")}
