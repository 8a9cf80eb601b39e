"""Running `salamander` subcommands as real processes from the tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def cli_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) with this checkout first on PYTHONPATH and unbuffered
    output, so the child runs the code under test and its lines arrive as they are printed."""
    base = dict(os.environ if env is None else env)
    path = [str(REPO), *[p for p in base.get("PYTHONPATH", "").split(os.pathsep) if p]]
    base["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(path))
    base["PYTHONUNBUFFERED"] = "1"
    return base


def salamander(
    *argv: str, timeout: float = 120.0, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``salamander ARGV`` to its end (from the repository root); stdout and stderr as text."""
    return subprocess.run(
        [sys.executable, "-m", "salamander", *argv],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=cli_env(env),
        check=False,
    )
