"""The offboard service stamps its messages and log records with its injected clock's wall time."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from hal.types import MocapSample
from offboard.config import load_offboard_config
from offboard.controllers import make_controller
from offboard.mocap.base import PushSource
from offboard.paths import make_path
from offboard.service import OffboardService
from wire.clock import LockstepClock
from wire.link import Link, LinkConfig
from wire.protocol import Command, cmd_key, decode

WALL_NS = 1_234_567_890_123_456_789


class FixedWallClock(LockstepClock):
    """Lockstep ticks and a wall clock that stands still."""

    def wall_ns(self) -> int:
        return WALL_NS


class ListRecorder:
    """Keeps every record with its stamp."""

    def __init__(self) -> None:
        self.records: list[tuple[str, dict, int | None]] = []

    def write(self, channel: str, message: dict, t_ns: int | None = None) -> None:
        self.records.append((channel, message, t_ns))


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def stepped():
    """Five service steps on the sine path with a pose at its start, commands caught by a peer."""
    cfg = load_offboard_config()
    path = make_path("sine", cfg.highlevel.path.spacing, cfg.highlevel.path)
    ep = f"tcp/127.0.0.1:{_port()}"
    got: list[bytes] = []
    lock = threading.Lock()

    def on_cmd(_key: str, payload: bytes) -> None:
        with lock:
            got.append(bytes(payload))

    with Link(LinkConfig(listen=[ep])) as peer, Link(LinkConfig(connect=[ep])) as link:
        peer.subscribe(cmd_key("stamps"), on_cmd)
        source = PushSource()
        source.start()
        recorder = ListRecorder()
        t = [0.0]
        service = OffboardService(
            cfg,
            link,
            path,
            make_controller("pure-pursuit"),
            FixedWallClock(0.05),
            robot_id="stamps",
            source=source,
            recorder=recorder,
            monotonic=lambda: t[0],
        )
        deadline = time.monotonic() + 5.0
        while not got and time.monotonic() < deadline:  # until the sessions are connected
            service.step()
            time.sleep(0.05)
        with lock:
            got.clear()
        for k in range(5):
            t[0] = 0.05 * k
            q = np.array([1.0, 0.0, 0.0, 0.0])
            source.push(MocapSample("salamander", t[0], t[0], np.array([0.0, 0.0, 0.1]), q))
            service.step()
        deadline = time.monotonic() + 5.0
        while len(got) < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        source.stop()
        with lock:
            return list(got), recorder.records


def test_commands_carry_the_clocks_wall_time(stepped) -> None:
    payloads, _ = stepped
    assert len(payloads) >= 5
    for p in payloads:
        msg = decode(p, Command)
        assert msg.header.stamp_ns == WALL_NS


def test_every_log_record_is_stamped_with_the_clocks_wall_time(stepped) -> None:
    _, records = stepped
    channels = {c for c, _, _ in records}
    assert {"/cmd", "/supervisor", "/pose"} <= channels
    assert {t for _, _, t in records} == {WALL_NS}
