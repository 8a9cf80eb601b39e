"""`--foxglove [PORT]`: a running service serves its channels over the Foxglove WebSocket
protocol, read-only; a missing extra or a busy port is a clear error (exit 2)."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.integration.telemetry.foxglove_decode import decoder

pytestmark = pytest.mark.hil

pytest.importorskip("foxglove", reason="the foxglove extra is part of .[all]")
from websockets.sync.client import connect  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def onboard():
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "salamander", "onboard", "--driver", "mujoco",
         "--zenoh-listen", f"tcp/127.0.0.1:{_free_port()}", "--foxglove", str(port),
         "--seconds", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "onboard ready" in line, proc.stderr.read() if proc.stderr else ""
        yield port
    finally:
        proc.terminate()
        proc.wait(30)


def _session(
    port: int, topics: set[str], n: int, also: frozenset[str] = frozenset()
) -> tuple[dict, dict, dict[str, list[bytes]]]:
    """serverInfo, the channels advertised by the time ``topics`` and ``also`` all were, and
    ``n`` messages per topic of ``topics`` (subscribed)."""
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
        info = json.loads(ws.recv(timeout=10))
        channels: dict[str, dict] = {}
        deadline = time.monotonic() + 20
        while not topics | also <= set(channels) and time.monotonic() < deadline:
            msg = ws.recv(timeout=10)
            if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                channels.update({c["topic"]: c for c in json.loads(msg)["channels"]})
        subs = {i: t for i, t in enumerate(sorted(topics), 1)}
        ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": i, "channelId": channels[t]["id"]} for i, t in subs.items()
                    ],
                }
            )
        )
        got: dict[str, list[bytes]] = {t: [] for t in topics}
        while any(len(v) < n for v in got.values()) and time.monotonic() < deadline:
            msg = ws.recv(timeout=10)
            if isinstance(msg, bytes) and msg[0] == MESSAGE_DATA:
                sub_id, _t_ns = struct.unpack_from("<IQ", msg, 1)
                got[subs[sub_id]].append(msg[13:])
    return info, channels, got


def test_a_client_receives_the_advertised_channels_and_their_messages(onboard) -> None:
    info, channels, got = _session(
        onboard, {"/tf", "/state"}, 3, frozenset({"/mocap_pose", "/joints/measured"})
    )
    assert info["op"] == "serverInfo"
    assert {"/tf", "/state", "/mocap_pose", "/joints/measured"} <= set(channels)
    assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert channels["/tf"]["encoding"] == "protobuf"
    decode = decoder("foxglove.FrameTransforms", base64.b64decode(channels["/tf"]["schema"]))
    frames = {
        (t.parent_frame_id, t.child_frame_id) for m in got["/tf"] for t in decode(m).transforms
    }
    assert frames
    assert all(p and c for p, c in frames)
    states = [json.loads(m) for m in got["/state"]]
    assert len(states) >= 3 and all(s["driver"] == "mujoco" for s in states)


def test_the_server_is_read_only(onboard) -> None:
    info, _, _ = _session(onboard, {"/state"}, 1)
    assert "clientPublish" not in info["capabilities"]
    assert "services" not in info["capabilities"]
    assert "parameters" not in info["capabilities"]


def test_a_busy_port_is_refused_naming_it(tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.run(
            [sys.executable, "-m", "salamander", "offboard", "--path", "straight",
             "--controller", "pi", "--foxglove", str(port)],
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
    assert proc.returncode == 2
    assert f"127.0.0.1:{port}" in proc.stderr
    assert "--foxglove" in proc.stderr


def test_without_the_extra_the_flag_says_how_to_install_it(tmp_path: Path) -> None:
    blocker = tmp_path / "foxglove"
    blocker.mkdir()
    (blocker / "__init__.py").write_text("raise ImportError('foxglove-sdk is not installed')\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-m", "salamander", "offboard", "--path", "straight",
         "--controller", "pi", "--foxglove"],
        capture_output=True, text=True, timeout=60, check=False, env=env,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "foxglove-sdk" in proc.stderr
    assert "salamander-stack[foxglove]" in proc.stderr
