"""A fake Qualisys QTM real-time server on loopback, speaking the RT protocol subset qtm_rt uses.

It answers the welcome message, ``version``, ``qtmversion``, ``getparameters 6d`` (the 6DOF
body list as XML) and ``streamframes`` with 6D (``6d``) or 6D-Euler (``6deuler``) data packets at a
fixed rate; bodies can be moved or marked untracked (NaN, as QTM sends) while streaming. Packet
layout: little-endian header ``<II`` (size including header, type), data payload ``<qII``
(timestamp in µs, frame number, component count), per component ``<II`` (size including this
header, type) then ``<ihh`` (body count, drop rate, out-of-sync rate) and per body 3 float32
positions in mm plus 9 float32 of the rotation matrix (column-major) or 3 Euler angles in degrees.
"""

from __future__ import annotations

import asyncio
import collections
import math
import struct
import threading
from collections.abc import Sequence
from types import TracebackType

import numpy as np

from hal.rotations import quat_normalize, quat_to_matrix

HEADER = struct.Struct("<II")
PACKET_ERROR, PACKET_COMMAND, PACKET_XML, PACKET_DATA = 0, 1, 2, 3
COMPONENT_6D, COMPONENT_6D_EULER = 5, 6
WELCOME = "QTM RT Interface connected"


def packet(kind: int, payload: bytes) -> bytes:
    """Frame ``payload`` with the RT header."""
    return HEADER.pack(HEADER.size + len(payload), kind) + payload


def text_packet(kind: int, text: str) -> bytes:
    """A command, error or XML packet: the text NUL-terminated."""
    return packet(kind, text.encode() + b"\0")


def euler_xyz_degrees(rotation: np.ndarray) -> tuple[float, float, float]:
    """Rotated-axes X-Y'-Z'' angles (deg) of a rotation matrix R = Rx(a1) Ry(a2) Rz(a3)."""
    r = rotation
    a2 = math.asin(max(-1.0, min(1.0, float(r[0, 2]))))
    a1 = math.atan2(-float(r[1, 2]), float(r[2, 2]))
    a3 = math.atan2(-float(r[0, 1]), float(r[0, 0]))
    return math.degrees(a1), math.degrees(a2), math.degrees(a3)


def parameters_xml(names: Sequence[str], version: str = "1.25") -> str:
    """The ``getparameters 6d`` reply describing ``names`` as 6DOF bodies."""
    bodies = "".join(
        f'<Body><Name>{n}</Name><Enabled>true</Enabled><Color R="255" G="0" B="0"/>'
        "<MaximumResidual>10</MaximumResidual><MinimumMarkersInBody>3</MinimumMarkersInBody>"
        '<BoneLengthTolerance>5</BoneLengthTolerance><Filter Preset="No filter"/>'
        "<Mesh><Name>mesh.obj</Name><Scale>1</Scale><Opacity>1</Opacity></Mesh>"
        "<Points>"
        '<Point X="0" Y="0" Z="0" Virtual="0" PhysicalId="0" Name="m1"/>'
        '<Point X="60" Y="0" Z="0" Virtual="0" PhysicalId="0" Name="m2"/>'
        '<Point X="0" Y="40" Z="0" Virtual="0" PhysicalId="0" Name="m3"/>'
        "</Points></Body>"
        for n in names
    )
    tag = f"QTM_Parameters_Ver_{version}"
    return (
        '<?xml version="1.0" encoding="UTF-8" standalone="yes"?>'
        f"<{tag}><The_6D><Bodies>{len(names)}</Bodies>{bodies}"
        "<Euler><First>Roll</First><Second>Pitch</Second><Third>Yaw</Third></Euler>"
        f"</The_6D></{tag}>"
    )


class FakeQtmServer:
    """QTM RT server on 127.0.0.1 in a background thread; use as a context manager."""

    def __init__(
        self,
        bodies: Sequence[str],
        rate_hz: float = 100.0,
        host: str = "127.0.0.1",
        port: int = 0,
        t0_us: int = 5_000_000,
        refuse_version: bool = False,
    ) -> None:
        self.host = host
        self.port = port
        self.rate_hz = rate_hz
        self.refuse_version = refuse_version
        self._names = list(bodies)
        self._poses: dict[str, tuple[np.ndarray, np.ndarray] | None] = {
            n: (np.zeros(3), np.eye(3)) for n in self._names
        }
        self._t0_us = t0_us
        self._frame = 0
        self._lock = threading.Lock()
        self.commands: list[str] = []
        self.sent: collections.deque[tuple[int, int]] = collections.deque(maxlen=10_000)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: asyncio.AbstractServer | None = None
        self._thread: threading.Thread | None = None
        self._tasks: set[asyncio.Task[None]] = set()

    # scene -----------------------------------------------------------------------------------
    def set_pose(self, name: str, position_m: Sequence[float], quaternion: Sequence[float]) -> None:
        """Place body ``name`` at ``position_m`` (m) with orientation ``quaternion`` (w, x, y, z)."""
        rot = quat_to_matrix(quat_normalize(np.asarray(quaternion, dtype=float)))
        with self._lock:
            self._poses[name] = (np.asarray(position_m, dtype=float) * 1000.0, rot)

    def set_untracked(self, name: str) -> None:
        """Make body ``name`` untracked: QTM then sends NaN for all its values."""
        with self._lock:
            self._poses[name] = None

    def timestamp_us(self, frame: int) -> int:
        """The capture timestamp the server puts on frame number ``frame``."""
        return self._t0_us + round(frame * 1e6 / self.rate_hz)

    # lifecycle -------------------------------------------------------------------------------
    def start(self) -> None:
        """Bind, serve in a background thread, and set :attr:`port` to the bound port."""
        ready = threading.Event()
        self._loop = asyncio.new_event_loop()

        def run() -> None:
            asyncio.set_event_loop(self._loop)
            self._server = self._loop.run_until_complete(
                asyncio.start_server(self._handle, self.host, self.port)
            )
            self.port = self._server.sockets[0].getsockname()[1]
            ready.set()
            self._loop.run_forever()

        self._thread = threading.Thread(target=run, name="fake-qtm", daemon=True)
        self._thread.start()
        ready.wait(10.0)

    def stop(self) -> None:
        """Close connections and the server and join the thread; idempotent."""
        loop, thread = self._loop, self._thread
        if loop is None or thread is None:
            return
        self._loop, self._thread = None, None

        async def shutdown() -> None:
            for task in list(self._tasks):
                task.cancel()
            if self._server is not None:
                self._server.close()
                await self._server.wait_closed()

        asyncio.run_coroutine_threadsafe(shutdown(), loop).result(10.0)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(10.0)
        loop.close()

    def __enter__(self) -> FakeQtmServer:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # protocol --------------------------------------------------------------------------------
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        stream: asyncio.Task[None] | None = None
        writer.write(text_packet(PACKET_COMMAND, WELCOME))
        try:
            while True:
                size, kind = HEADER.unpack(await reader.readexactly(HEADER.size))
                body = await reader.readexactly(size - HEADER.size)
                text = body.rstrip(b"\0").decode(errors="replace").strip()
                self.commands.append(text)
                if kind != PACKET_COMMAND:
                    writer.write(text_packet(PACKET_ERROR, "Only commands are supported"))
                    continue
                words = text.lower().split()
                if stream is not None and words[:1] == ["streamframes"]:
                    stream.cancel()
                    stream = None
                reply = self._reply(words)
                if isinstance(reply, list):
                    stream = asyncio.create_task(self._stream(writer, reply))
                elif reply is not None:
                    writer.write(reply)
                await writer.drain()
        except (asyncio.IncompleteReadError, ConnectionError, asyncio.CancelledError):
            pass
        finally:
            if stream is not None:
                stream.cancel()
            writer.close()
            self._tasks.discard(task)

    def _reply(self, words: list[str]) -> bytes | list[int] | None:
        match words:
            case ["version", v]:
                if self.refuse_version:
                    return text_packet(PACKET_ERROR, f"Version {v} not supported")
                return text_packet(PACKET_COMMAND, f"Version set to {v}")
            case ["qtmversion"]:
                return text_packet(PACKET_COMMAND, "QTM Version is 2024.1 (fake)")
            case ["byteorder"]:
                return text_packet(PACKET_COMMAND, "Byte order is little endian")
            case ["getparameters", *parts] if set(parts) <= {"6d", "all"} and parts:
                return text_packet(PACKET_XML, parameters_xml(self._names))
            case ["streamframes", "stop"]:
                return None
            case ["streamframes", _frames, *components] if components:
                kinds = {"6d": COMPONENT_6D, "6deuler": COMPONENT_6D_EULER}
                if not set(components) <= set(kinds):
                    return text_packet(PACKET_ERROR, f"Unsupported component in {components}")
                return [kinds[c] for c in components]
        return text_packet(PACKET_ERROR, "Parse error")

    async def _stream(self, writer: asyncio.StreamWriter, components: list[int]) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.rate_hz
        deadline = loop.time()
        while True:
            writer.write(self._data_packet(components))
            await writer.drain()
            deadline += period
            await asyncio.sleep(max(0.0, deadline - loop.time()))

    def _data_packet(self, components: list[int]) -> bytes:
        with self._lock:
            frame = self._frame
            self._frame += 1
            poses = [self._poses.get(n) for n in self._names]
        ts = self.timestamp_us(frame)
        self.sent.append((frame, ts))
        parts = []
        for kind in components:
            body = struct.pack("<ihh", len(poses), 0, 0)
            for pose in poses:
                if pose is None:
                    n = 12 if kind == COMPONENT_6D else 6
                    body += struct.pack(f"<{n}f", *([math.nan] * n))
                    continue
                pos, rot = pose
                body += struct.pack("<3f", *pos)
                if kind == COMPONENT_6D:
                    body += struct.pack("<9f", *rot.flatten(order="F"))
                else:
                    body += struct.pack("<3f", *euler_xyz_degrees(rot))
            parts.append(HEADER.pack(HEADER.size + len(body), kind) + body)
        return packet(PACKET_DATA, struct.pack("<qII", ts, frame, len(parts)) + b"".join(parts))
