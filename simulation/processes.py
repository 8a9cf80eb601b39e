"""The stack's processes as children: `salamander` subcommands run by the demo, the fleet demo,
the hardware-in-the-loop tests and the benchmarks.

A :class:`Child` is a `python -m salamander ...` in its own process group that gets SIGTERM when
its parent dies (so a killed parent leaves no orphan), with its stdout lines kept for
``wait_for_line`` and its stderr in a file for the error message; ``stop()`` sends SIGINT, then
SIGKILL to the whole group after a timeout.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the parent dies, so a killed demo leaves no orphan."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """A `salamander` subcommand in its own process group, with stdout lines and a stderr tail."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> None:
        self.name = name
        self.argv = [sys.executable, "-m", "salamander", *argv]
        self._err = tempfile.TemporaryFile()  # noqa: SIM115 - closed in stop()
        self.lines: collections.deque[str] = collections.deque(maxlen=10000)
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(
            self.argv,
            stdout=subprocess.PIPE,
            stderr=self._err,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent,
            env=env,
            text=True,
        )
        self._reader = threading.Thread(target=self._read, name=f"{name}-stdout", daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        """Process id (also the process-group id)."""
        return self.proc.pid

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_for_line(self, text: str, timeout: float) -> bool:
        """True once a stdout line contains ``text``; False on timeout or if the child exits."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if any(text in line for line in self.lines):
                    return True
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._reader.is_alive()):
                    return False
                self._cond.wait(min(left, 0.1))

    def last_line_starting(self, prefix: str) -> str | None:
        """The newest stdout line that starts with ``prefix`` (None before one)."""
        with self._cond:
            for line in reversed(self.lines):
                if line.startswith(prefix):
                    return line
        return None

    def stdout_text(self) -> str:
        """Everything printed so far (after the child exits: all of it)."""
        if self.proc.poll() is not None:
            self._reader.join(timeout=5.0)
        with self._cond:
            return "\n".join(self.lines)

    def stderr_tail(self, n: int = 20) -> str:
        """The last ``n`` lines the child wrote to stderr."""
        self._err.seek(0)
        text = self._err.read().decode(errors="replace")
        return "\n".join(text.splitlines()[-n:])

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the child's process group (no-op once it is gone)."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, sig)

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGINT, wait ``timeout``, then SIGKILL; reaps the child and returns its exit status."""
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout)
        # Kill the whole group even if the leader exited: nothing of it may outlive the demo.
        self.signal(signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(5.0)
        self._reader.join(timeout=5.0)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._err.close()
        return self.proc.returncode


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time (s) of ``pid`` from /proc/<pid>/stat; None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_share(
    a: tuple[float | None, float] | None, b: tuple[float | None, float] | None
) -> float | None:
    """CPU seconds per wall second between two readings (1.0 = one core busy)."""
    if a is None or b is None or a[0] is None or b[0] is None or b[1] <= a[1]:
        return None
    return (b[0] - a[0]) / (b[1] - a[1])


class ChildError(RuntimeError):
    """A child process failed; the message includes its stderr tail."""


def child_failed(child: Child, what: str) -> ChildError:
    """The error for ``child`` having done ``what`` (e.g. "exited early"), with its stderr tail."""
    return ChildError(
        f"{child.name} {what} (exit status {child.proc.poll()}); last lines of its stderr:\n"
        f"{child.stderr_tail()}"
    )
