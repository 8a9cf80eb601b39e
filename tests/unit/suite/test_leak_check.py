"""The suite's leak check fails a test that leaves a thread or a child process behind."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.cli import REPO, cli_env

LEAKY = """
import subprocess
import sys
import threading
import time


def test_joins_its_thread():
    t = threading.Thread(target=time.sleep, args=(0.01,))
    t.start()
    t.join()


def test_leaves_a_thread():
    threading.Thread(target=time.sleep, args=(3,), daemon=True).start()


def test_leaves_a_child_process():
    subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3)"])
"""


def test_leaked_threads_and_processes_are_errors_and_a_joined_thread_is_not(tmp_path: Path) -> None:
    (tmp_path / "conftest.py").write_text((REPO / "tests" / "conftest.py").read_text())
    (tmp_path / "test_leaky.py").write_text(LEAKY)
    env = cli_env()
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={**env, "TESTS_LEAK_GRACE_S": "0.2"},
        check=False,
    )
    text = out.stdout
    # The leaky tests pass their own asserts; the leak check errors at their teardown.
    assert "3 passed" in text and "2 errors" in text, text
    assert "test left threads running" in text
    assert "test left child processes running" in text
