"""Vicon, OptiTrack, VRPN, Qualisys (and a mock) through libmotioncapture's ``motioncapture`` binding.

The binding's ``connect`` blocks without a timeout when the server is absent and holds the GIL
while it does, so a thread cannot time it out: the client runs in a child process that writes
frames as JSON lines to a pipe, and a connect that does not finish in ``connect_timeout_s`` kills the child.
The binding exposes no capture timestamps, so ``t_capture`` is the receive time (local
monotonic clock); set the fusion's ``latency_s`` to the system's known latency.
"""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import IO

import numpy as np

from hal.errors import DriverIOError, DriverTimeoutError
from offboard.mocap.base import MocapSample, MocapSource, TrunkOffset
from typedconfig import bounded, choice

SYSTEMS = ("vicon", "optitrack", "qualisys", "vrpn", "mock")


@dataclass(frozen=True)
class MotionCaptureConfig:
    """Which system, where, and the robot body; ``options`` are passed to libmotioncapture as-is."""

    system: str = choice("vicon", SYSTEMS)
    hostname: str = "localhost"
    body: str = "salamander"
    options: dict[str, str] = bounded({})
    connect_timeout_s: float = bounded(5.0, 0.1, 120.0)
    trunk_offset: TrunkOffset | None = None

    def backend_config(self) -> dict[str, str]:
        """The string-to-string mapping libmotioncapture's connect() takes."""
        cfg = {"hostname": self.hostname}
        cfg.update({str(k): str(v) for k, v in self.options.items()})
        return cfg


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (a stuck connect keeps the GIL)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the parent's stop() still kills the child


def _client(system: str, cfg: dict[str, str]) -> None:
    """Child process: connect, then write one JSON line per mocap frame to stdout."""
    _die_with_parent()
    out = sys.stdout
    try:
        import motioncapture  # vendor library: only in the child process

        mc = motioncapture.connect(system, cfg)
    except Exception as exc:  # the binding raises bare RuntimeError/TypeError from C++
        out.write(json.dumps({"error": f"{type(exc).__name__}: {exc}"}) + "\n")
        out.flush()
        return
    out.write(json.dumps({"connected": True}) + "\n")
    out.flush()
    try:
        while True:
            mc.waitForNextFrame()
            t_receive = time.monotonic()
            bodies = []
            for name, rb in mc.rigidBodies.items():
                q = rb.rotation
                bodies.append([name, [float(v) for v in rb.position], [q.w, q.x, q.y, q.z]])
            out.write(json.dumps({"t": t_receive, "bodies": bodies}) + "\n")
            out.flush()
    except (BrokenPipeError, KeyboardInterrupt):
        pass


class MotionCaptureSource(MocapSource):
    """Any libmotioncapture system; a body missing from a frame is published as untracked."""

    config_class = MotionCaptureConfig

    def __init__(self, config: MotionCaptureConfig | None = None) -> None:
        self.config = config or MotionCaptureConfig()
        super().__init__(self.config.body, self.config.trunk_offset)
        self._process: subprocess.Popen[str] | None = None
        self._reader: threading.Thread | None = None
        self._stopping = threading.Event()

    @property
    def where(self) -> str:
        """System and host, for messages."""
        return f"{self.config.system} at {self.config.hostname!r}"

    def _start(self) -> None:
        cfg = self.config
        request = json.dumps({"system": cfg.system, "cfg": cfg.backend_config()})
        self._process = subprocess.Popen(
            [sys.executable, "-m", __name__, request],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        stdout = self._process.stdout
        # The child's imports count against the timeout too; they take well under a second.
        if stdout is None or not select.select([stdout], [], [], cfg.connect_timeout_s)[0]:
            self._kill_child()
            raise DriverTimeoutError(
                f"motioncapture: no connection to {self.where} within {cfg.connect_timeout_s} s; "
                "check that the mocap server runs and streams, the hostname and the network "
                "(libmotioncapture's connect has no timeout of its own)"
            )
        line = stdout.readline()
        try:
            msg = json.loads(line) if line else {"error": "the client process exited"}
        except json.JSONDecodeError:
            msg = {"error": f"unexpected output {line!r}"}
        if not msg.get("connected"):
            self._kill_child()
            raise DriverIOError(f"motioncapture: could not connect to {self.where}: {msg['error']}")
        self._stopping.clear()
        self._reader = threading.Thread(
            target=self._read, args=(stdout,), name="motioncapture", daemon=True
        )
        self._reader.start()

    def _read(self, stdout: IO[str]) -> None:
        seen: set[str] = {self.config.body}
        for line in stdout:
            try:
                msg = json.loads(line)
                t_receive = float(msg["t"])
                frame = [
                    (str(n), np.asarray(p, float), np.asarray(q, float))
                    for n, p, q in msg["bodies"]
                ]
            except (ValueError, KeyError, TypeError):
                self._count_malformed()
                continue
            present = set()
            for name, position, quaternion in frame:
                present.add(name)
                seen.add(name)
                self._publish(MocapSample(name, t_receive, t_receive, position, quaternion))
            for name in seen - present:
                self._publish(MocapSample.untracked(name, t_receive, t_receive))
        if not self._stopping.is_set():
            self._fail(DriverIOError(f"motioncapture: the client for {self.where} exited"))

    def _stop(self) -> None:
        self._stopping.set()
        self._kill_child()  # closes the child's stdout, which ends the reader
        if self._reader is not None:
            self._reader.join(5.0)
            self._reader = None

    def _kill_child(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        # waitForNextFrame or connect can block for ever on a silent server: no polite stop.
        process.kill()
        process.wait(5.0)
        if process.stdout is not None:
            process.stdout.close()


if __name__ == "__main__":
    _request = json.loads(sys.argv[1])
    _client(_request["system"], _request["cfg"])
