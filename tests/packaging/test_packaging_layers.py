"""Dependency lines hold: hal <- onboard <- offboard, training libraries only in training."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_import_contracts_hold() -> None:
    lint = Path(sys.executable).parent / "lint-imports"
    out = subprocess.run([str(lint)], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_onboard_command_never_loads_onnxruntime_or_torch() -> None:
    code = (
        "import sys\n"
        "from salamander.cli import main\n"
        "try:\n    main(['onboard', '--help'])\nexcept SystemExit:\n    pass\n"
        "import hal.drivers.mujoco, onboard.locomotion.controller\n"
        "bad = [m for m in ('onnxruntime', 'torch', 'stable_baselines3') if m in sys.modules]\n"
        "print(bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
