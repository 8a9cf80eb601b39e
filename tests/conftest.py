"""Fixtures of the whole suite: the robot description, and the leak check every test runs under.

The leak check (python-can's autouse leak fixture): a test must join the threads and reap the
child processes it started. Threads and processes that exist before the test (those of session or
module fixtures) are not its own. Zenoh's callback threads end a moment after their session
closes, and a stopped child a moment after its signal, so both get ``LEAK_GRACE_S`` to go
($TESTS_LEAK_GRACE_S, default 5 s).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator

import psutil
import pytest

from hal.robot import RobotDescription, load_robot

LEAK_GRACE_S = float(os.environ.get("TESTS_LEAK_GRACE_S", "5.0"))
#: helper processes the standard library starts once and keeps for the whole session
SESSION_HELPERS = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")


@pytest.fixture(scope="session")
def robot() -> RobotDescription:
    """The salamander description, loaded once."""
    return load_robot("salamander")


def _child_processes() -> dict[int, psutil.Process]:
    out = {}
    for p in psutil.Process().children(recursive=True):
        try:
            if p.status() == psutil.STATUS_ZOMBIE:
                continue  # dead; reaped when its Popen is collected
            if any(h in " ".join(p.cmdline()) for h in SESSION_HELPERS):
                continue
            out[p.pid] = p
        except psutil.NoSuchProcess:
            continue
    return out


def _new_threads(before: set[threading.Thread]) -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t not in before and t.is_alive()]


def _new_processes(before: dict[int, psutil.Process]) -> list[str]:
    return [
        f"{pid} {' '.join(p.cmdline()[:4])}"
        for pid, p in _child_processes().items()
        if pid not in before
    ]


@pytest.fixture(autouse=True)
def no_leaks() -> Iterator[None]:
    """Fail a test that leaves a thread running or a child process alive."""
    threads = set(threading.enumerate())
    processes = _child_processes()
    yield
    deadline = time.monotonic() + LEAK_GRACE_S
    while (_new_threads(threads) or _new_processes(processes)) and time.monotonic() < deadline:
        time.sleep(0.01)
    left = [t.name for t in _new_threads(threads)]
    assert not left, f"test left threads running: {left}"
    procs = _new_processes(processes)
    assert not procs, f"test left child processes running: {procs}"
