"""Qualisys QTM source: the 6DOF real-time stream over TCP via ``qtm-rt`` (imported on start).

QTM sends positions in mm and timestamps in µs since the start of the measurement; this source
turns them into metres and seconds (``t_capture``, QTM's clock). A body QTM does not track comes as
NaN and is published as ``tracked=False``.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hal.errors import DriverIOError, DriverTimeoutError
from hal.rotations import quat_from_euler_xyz, quat_from_matrix
from offboard.mocap.base import MocapSample, MocapSource, TrunkOffset, UnknownBodyError
from typedconfig import bounded, choice


@dataclass(frozen=True)
class QualisysConfig:
    """Where QTM is, which 6DOF body is the robot, and what to stream."""

    host: str = "127.0.0.1"
    port: int = bounded(22223, 1, 65535)
    body: str = "salamander"
    component: str = choice("6d", ("6d", "6deuler"))
    frames: str = "allframes"
    protocol_version: str = "1.25"
    timeout_s: float = bounded(5.0, 0.1, 60.0)
    trunk_offset: TrunkOffset | None = None

    def __post_init__(self) -> None:
        if self.frames != "allframes" and not self.frames.startswith(
            ("frequency:", "frequencydivisor:")
        ):
            raise ValueError(
                f"frames must be allframes, frequency:N or frequencydivisor:N, got {self.frames!r}"
            )


def body_names(parameters_xml: str | bytes) -> list[str]:
    """6DOF body names in stream order from a ``getparameters 6d`` XML reply."""
    root = ET.fromstring(parameters_xml)
    # Only The_6D/Body/Name: bodies also hold Mesh/Name, which is not a body.
    return [(b.findtext("Name") or "").strip() for b in root.iterfind("The_6D/Body")]


def decode_6d(packet: Any, component: str) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """Per body in stream order: (position m, quaternion wxyz) or None when untracked (NaN)."""
    got = packet.get_6d() if component == "6d" else packet.get_6d_euler()
    if got is None:
        raise ValueError(f"packet has no {component} component")
    _info, bodies = got
    out: list[tuple[np.ndarray, np.ndarray] | None] = []
    for position, rotation in bodies:
        p = np.array([position.x, position.y, position.z], dtype=float) / 1000.0
        if component == "6d":
            values = np.asarray(rotation.matrix, dtype=float)
        else:
            values = np.array([rotation.a1, rotation.a2, rotation.a3], dtype=float)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(values))):
            out.append(None)
            continue
        if component == "6d":
            # QTM stores the rotation matrix column by column.
            q = quat_from_matrix(values.reshape(3, 3, order="F"))
        else:
            roll, pitch, yaw = (math.radians(v) for v in values)
            q = quat_from_euler_xyz(roll, pitch, yaw)
        out.append((p, q))
    return out


class QualisysSource(MocapSource):
    """Streams every 6DOF body from QTM; the configured ``body`` must exist in QTM's 6DOF list."""

    config_class = QualisysConfig

    def __init__(self, config: QualisysConfig | None = None) -> None:
        self.config = config or QualisysConfig()
        super().__init__(self.config.body, self.config.trunk_offset)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._conn: Any = None
        self._names: list[str] = []
        self._stopping = False

    @property
    def where(self) -> str:
        """``host:port`` of the QTM server, for messages."""
        return f"{self.config.host}:{self.config.port}"

    @property
    def available_bodies(self) -> tuple[str, ...]:
        """Body names QTM reported at connect."""
        return tuple(self._names)

    def _start(self) -> None:
        self._stopping = False
        loop = asyncio.new_event_loop()
        self._loop = loop
        self._thread = threading.Thread(target=loop.run_forever, name="qualisys", daemon=True)
        self._thread.start()
        future = asyncio.run_coroutine_threadsafe(self._connect(), loop)
        try:
            future.result(3 * self.config.timeout_s + 1.0)
        except BaseException:
            future.cancel()
            self._shutdown_loop()
            raise

    async def _connect(self) -> None:
        import qtm_rt  # vendor library: imported only when a Qualisys source starts

        cfg = self.config
        try:
            conn = await asyncio.wait_for(
                qtm_rt.connect(
                    cfg.host,
                    cfg.port,
                    version=cfg.protocol_version,
                    on_disconnect=self._on_disconnect,
                    timeout=cfg.timeout_s,
                    loop=asyncio.get_running_loop(),
                ),
                cfg.timeout_s,
            )
        except TimeoutError:
            raise DriverTimeoutError(
                f"QTM at {self.where} did not answer within {cfg.timeout_s} s; check the host "
                "address, the network and that QTM is running"
            ) from None
        if conn is None:  # qtm_rt.connect logs and returns None instead of raising
            raise DriverIOError(
                f"could not connect to QTM at {self.where}: check that QTM is running with "
                "real-time output enabled, the host address, and the port (the RT port is 22223)"
            )
        self._conn = conn
        try:
            xml = await conn.get_parameters(["6d"])
            self._names = body_names(xml)
            if cfg.body not in self._names:
                listed = names_or_none(self._names)
                raise UnknownBodyError(
                    f"QTM at {self.where} has no 6DOF body named {cfg.body!r}; available bodies: "
                    f"{listed}. Define the rigid body in QTM (Project Options > 6DOF Tracking) or "
                    "set mocap.qualisys.body to one of these"
                )
            await conn.stream_frames(
                frames=cfg.frames, components=[cfg.component], on_packet=self._on_packet
            )
        except (qtm_rt.QRTCommandException, TimeoutError, ET.ParseError) as exc:
            conn.disconnect()
            raise DriverIOError(f"QTM at {self.where} refused the 6DOF stream: {exc}") from exc
        except UnknownBodyError:
            conn.disconnect()
            raise

    def _on_packet(self, packet: Any) -> None:
        t_receive = time.monotonic()
        try:
            t_capture = packet.timestamp * 1e-6
            poses = decode_6d(packet, self.config.component)
        except (ValueError, IndexError, KeyError, ArithmeticError):
            self._count_malformed()
            return
        for name, pose in zip(self._names, poses, strict=False):
            if pose is None:
                self._publish(MocapSample.untracked(name, t_capture, t_receive))
            else:
                self._publish(MocapSample(name, t_capture, t_receive, pose[0], pose[1]))
        # A body listed in the parameters but missing from the packet is a dropout too.
        for name in self._names[len(poses) :]:
            self._publish(MocapSample.untracked(name, t_capture, t_receive))

    def _on_disconnect(self, exc: BaseException | None) -> None:
        if not self._stopping:
            self._fail(DriverIOError(f"QTM at {self.where} closed the connection ({exc})"))

    def _stop(self) -> None:
        self._stopping = True
        loop, conn = self._loop, self._conn
        if loop is not None and conn is not None:

            async def close() -> None:
                if conn.has_transport():
                    await conn.stream_frames_stop()
                    conn.disconnect()

            # The connection is going away anyway; the loop is stopped below.
            with contextlib.suppress(TimeoutError, ConnectionError, RuntimeError):
                asyncio.run_coroutine_threadsafe(close(), loop).result(self.config.timeout_s)
        self._shutdown_loop()

    def _shutdown_loop(self) -> None:
        self._stopping = True
        loop, thread = self._loop, self._thread
        self._loop, self._thread, self._conn = None, None, None
        if loop is None or thread is None:
            return
        loop.call_soon_threadsafe(loop.stop)
        thread.join(10.0)
        loop.close()


def names_or_none(names: Sequence[str]) -> str:
    """Comma-separated quoted names, or ``none``."""
    return ", ".join(repr(n) for n in names) or "none"
