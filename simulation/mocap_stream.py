"""The simulated mocap: a mock of the trunk pose (rate, noise, latency, dropouts) and its stream.

:class:`MocapMock` is pure (time is an argument, randomness an injected
``numpy.random.Generator``); `salamander eval` and training use it directly. :class:`MocapStream`
publishes it the way a motion-capture system would, beside the onboard service of a simulated
robot (`salamander onboard --driver mujoco` attaches it), so the offboard's ``sim`` mocap source
sees the same kind of measurement as eval and training.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hal import compiled
from hal.rotations import quat_from_yaw, quat_mul
from hal.types import MocapSample, Pose
from typedconfig import ConfigError, bounded, load_section
from wire.protocol import MocapPose, mocap_key
from wire.protocol.keys import validate_name

if TYPE_CHECKING:
    from onboard.service import ServiceOutputs


def _take(times, nxt, interval, rows):
    """The rows of increasing ``times`` that take a frame when offered in turn from next
    capture time ``nxt``, into ``rows``; returns how many and the next capture time after."""
    n = 0
    for k in range(times.shape[0]):
        t = times[k]
        if t + 1e-12 >= nxt:
            rows[n] = k
            n += 1
            nxt = max(nxt + interval, t)
    return n, nxt


def _store(rows, n, times, positions, orientations, offset, noise, noise_m, latency, a, out):
    """Frames of ``rows[:n]`` into rows ``a`` on of the mock's arrays ``out`` (times, positions,
    orientations): position plus world offset plus ``noise`` times ``noise_m`` (each rounded
    as the array form rounds it), receive time capture time plus ``latency``."""
    t_out, pos_out, ori_out = out
    for i in range(n):
        k = rows[i]
        r = a + i
        for j in range(3):
            v = positions[k, j] + offset[j]
            if noise_m > 0.0:
                v = v + noise[i, j] * noise_m
            pos_out[r, j] = v
        for j in range(orientations.shape[1]):
            ori_out[r, j] = orientations[k, j]
        t_out[r, 0] = times[k]
        t_out[r, 1] = times[k] + latency


# The compiled (_take, _store) once loaded, False without numba: the numpy path runs instead.
_kernels: Any = None


def _compiled() -> Any:
    global _kernels
    if _kernels is None:
        _kernels = (compiled.jit(_take), compiled.jit(_store)) if compiled.AVAILABLE else False
    return _kernels


@dataclass(frozen=True)
class SimMocapConfig:
    """How the simulated mocap degrades the true trunk pose."""

    rate_hz: float = bounded(100.0, 1.0, 1000.0)
    noise_m: float = bounded(0.0, 0.0, 0.1)  # std of position noise per axis
    noise_rad: float = bounded(0.0, 0.0, 0.2)  # std of yaw noise
    latency_s: float = bounded(0.0, 0.0, 0.5)
    dropout_prob: float = bounded(0.0, 0.0, 1.0)  # chance that a frame is untracked
    # Where the simulated world's origin lies in the mocap frame (robots side by side), m.
    world_x_m: float = bounded(0.0, -1000.0, 1000.0)
    world_y_m: float = bounded(0.0, -1000.0, 1000.0)


class MocapMock:
    """Samples the true pose at ``rate_hz``, then delivers each frame ``latency_s`` later.

    Frames are :class:`~hal.types.MocapSample` of ``body`` on the simulation's clock: captured at
    ``t_capture``, received at ``t_capture + latency_s``; an untracked frame keeps the true pose.
    Frames in flight wait in preallocated arrays (rows ``head`` to ``tail``; compacted, or grown
    when more are in flight than ever before), so capturing allocates no object per frame; a
    sample is built when a frame is handed out. A frame captured with its rotation matrix
    (:meth:`capture_matrices`) gets its quaternion then too, so the frames :meth:`newest` drops
    unread cost no conversion.
    """

    def __init__(self, cfg: SimMocapConfig, rng: np.random.Generator, body: str = "trunk") -> None:
        self.cfg = cfg
        self.rng = rng
        self.body = body
        self._next_capture = 0.0
        self._interval = 1.0 / cfg.rate_hz
        self._offset = np.array([cfg.world_x_m, cfg.world_y_m, 0.0])
        self._noise = np.empty(3)
        # Per-frame random draws (dropouts, yaw noise) decide frames one at a time.
        self._per_frame = cfg.dropout_prob > 0.0 or cfg.noise_rad > 0.0
        cap = 2 * (int(cfg.latency_s * cfg.rate_hz) + 16)
        self._t = np.empty((cap, 2))  # t_capture, t_receive
        self._pos = np.empty((cap, 3))
        self._quat = np.empty((cap, 4))
        self._tracked = np.empty(cap, dtype=bool)
        self._mat = np.empty((cap, 9))  # the rotation of a frame whose quaternion is pending
        self._from_mat = np.zeros(cap, dtype=bool)
        self._yaw_noise = np.zeros(cap)  # drawn at capture, applied with a pending quaternion
        self._rows = np.empty(0, dtype=np.int64)  # scratch of the compiled capture
        self._noise_none = np.zeros((0, 3))
        self._head = 0
        self._tail = 0

    def reset(self, t: float = 0.0) -> None:
        """Forget queued frames; the next capture is at ``t``."""
        self._head = self._tail = 0
        self._next_capture = t

    def due(self, t: float) -> bool:
        """Whether :meth:`capture` at time ``t`` would take a frame (callers can skip the pose)."""
        return t + 1e-12 >= self._next_capture

    def due_at(self, times: np.ndarray) -> np.ndarray:
        """Which of the increasing ``times`` would take a frame when offered in turn (no state
        changes): a caller stepping several ticks at once reads the pose at those only."""
        out = np.zeros(len(times), dtype=bool)
        kernels = _compiled()
        if kernels:
            rows = np.empty(len(times), dtype=np.int64)
            n, _ = kernels[0](times, self._next_capture, self._interval, rows)
            out[rows[:n]] = True
            return out
        nxt, interval = self._next_capture, self._interval
        for i, t in enumerate(times.tolist()):
            if t + 1e-12 >= nxt:
                out[i] = True
                nxt = max(nxt + interval, t)
        return out

    def capture(self, t: float, pose: Pose) -> None:
        """Offer the true pose at time ``t``; it is captured if a frame is due."""
        self.capture_arrays(t, pose.position, pose.quaternion)

    def capture_arrays(self, t: float, position: np.ndarray, quaternion: np.ndarray) -> None:
        """:meth:`capture` of a pose given as its position (3,) and quaternion (4,), copied."""
        if not t + 1e-12 >= self._next_capture:
            return
        self._next_capture = max(self._next_capture + self._interval, t)
        self._capture_one(t, position, quaternion, False)

    def _capture_one(
        self, t: float, position: np.ndarray, orientation: np.ndarray, matrix: bool
    ) -> None:
        """Store one due frame with its random draws: dropout, position noise, yaw noise."""
        cfg, rng = self.cfg, self.rng
        tracked = not (cfg.dropout_prob > 0.0 and rng.random() < cfg.dropout_prob)
        k = self._reserve(1)
        pos = self._pos[k]
        np.add(position, self._offset, out=pos)
        if cfg.noise_m > 0.0:
            # normal(0, s) draws s * standard_normal: the same numbers without an array each.
            noise = rng.standard_normal(out=self._noise)
            noise *= cfg.noise_m
            pos += noise
        yaw_noise = float(rng.normal(0.0, cfg.noise_rad)) if cfg.noise_rad > 0.0 else 0.0
        if matrix:
            self._mat[k] = orientation
            self._yaw_noise[k] = yaw_noise
        elif cfg.noise_rad > 0.0:
            self._quat[k] = quat_mul(quat_from_yaw(yaw_noise), orientation)
        else:
            self._quat[k] = orientation
        self._from_mat[k] = matrix
        self._t[k, 0] = t
        self._t[k, 1] = t + cfg.latency_s
        self._tracked[k] = tracked

    def capture_frames(
        self, times: np.ndarray, positions: np.ndarray, quaternions: np.ndarray
    ) -> None:
        """:meth:`capture_arrays` for each row in turn (``times`` increasing): the same frames
        and random draws, written in one pass when no per-frame draw decides a frame's fate
        (no dropouts, no yaw noise)."""
        self._capture_rows(times, positions, quaternions, False)

    def capture_matrices(
        self, times: np.ndarray, positions: np.ndarray, matrices: np.ndarray
    ) -> None:
        """:meth:`capture_frames` with each orientation given as its rotation matrix (row-major,
        (n, 9)); a frame's quaternion (``mju_mat2Quat``, then its yaw noise) is computed when it
        is handed out. Rows that are not due are never read."""
        self._capture_rows(times, positions, matrices, True)

    def _capture_rows(
        self, times: np.ndarray, positions: np.ndarray, orientations: np.ndarray, matrix: bool
    ) -> None:
        kernels = _compiled()
        if kernels and not self._per_frame:
            self._capture_compiled(kernels, times, positions, orientations, matrix)
            return
        nxt, interval = self._next_capture, self._interval
        taken = []
        for k, t in enumerate(times.tolist()):
            if t + 1e-12 >= nxt:
                taken.append(k)
                nxt = max(nxt + interval, t)
        self._next_capture = nxt
        n = len(taken)
        if not n:
            return
        if self._per_frame:
            for k in taken:
                self._capture_one(float(times[k]), positions[k], orientations[k], matrix)
            return
        if n < len(times):
            rows = _as_slice(taken)
            times, positions, orientations = times[rows], positions[rows], orientations[rows]
        cfg = self.cfg
        a = self._reserve(n)
        b = a + n
        pos = self._pos[a:b]
        np.add(positions, self._offset, out=pos)
        if cfg.noise_m > 0.0:
            # normal(0, s) draws s * standard_normal, element after element: one call draws
            # the frames' noise in their order.
            pos += self.rng.standard_normal((n, 3)) * cfg.noise_m
        if matrix:
            self._mat[a:b] = orientations
        else:
            self._quat[a:b] = orientations
        self._from_mat[a:b] = matrix
        self._t[a:b, 0] = times
        np.add(times, cfg.latency_s, out=self._t[a:b, 1])
        self._tracked[a:b] = True

    def _capture_compiled(
        self,
        kernels: Any,
        times: np.ndarray,
        positions: np.ndarray,
        orientations: np.ndarray,
        matrix: bool,
    ) -> None:
        """The one-pass capture of :meth:`_capture_rows` in two compiled calls: the due rows,
        then (after the noise of exactly those frames is drawn) their copy into the arrays."""
        take, store = kernels
        rows = self._rows if len(self._rows) >= len(times) else np.empty(len(times), np.int64)
        self._rows = rows
        n, self._next_capture = take(times, self._next_capture, self._interval, rows)
        if not n:
            return
        cfg = self.cfg
        a = self._reserve(n)
        noise = self.rng.standard_normal((n, 3)) if cfg.noise_m > 0.0 else self._noise_none
        ori = self._mat if matrix else self._quat
        store(
            rows,
            n,
            np.ascontiguousarray(times, dtype=float),
            np.ascontiguousarray(positions, dtype=float),
            np.ascontiguousarray(orientations, dtype=float),
            self._offset,
            noise,
            cfg.noise_m,
            cfg.latency_s,
            a,
            (self._t, self._pos, ori),
        )
        self._from_mat[a : a + n] = matrix
        self._tracked[a : a + n] = True

    def _reserve(self, n: int) -> int:
        """Room for ``n`` more frames at the tail; the first new row."""
        cap = len(self._tracked)
        if self._tail + n > cap:
            live = slice(self._head, self._tail)
            count = self._tail - self._head
            if count + n > cap // 2:  # grow: double, or more
                cap = 2 * max(cap, count + n)
            for name in ("_t", "_pos", "_quat", "_tracked", "_mat", "_from_mat", "_yaw_noise"):
                a = getattr(self, name)
                fresh = np.empty((cap, *a.shape[1:]), a.dtype)
                fresh[:count] = a[live]
                setattr(self, name, fresh)
            self._head, self._tail = 0, count
        k = self._tail
        self._tail += n
        return k

    def _delivered(self, t: float) -> int:
        """How many of the oldest queued frames are delivered by ``t``."""
        n, head, tail, receive = 0, self._head, self._tail, self._t[:, 1]
        while head + n < tail and receive[head + n] <= t + 1e-12:
            n += 1
        return n

    def _sample(self, k: int) -> MocapSample:
        quat = self._quat[k]
        if self._from_mat[k]:
            # Imported here: MuJoCo reads MUJOCO_GL at import, and a video run sets it after
            # this module is loaded (simulation/video.py).
            from mujoco import mju_mat2Quat

            mju_mat2Quat(quat, self._mat[k])
            if self.cfg.noise_rad > 0.0:
                quat[:] = quat_mul(quat_from_yaw(float(self._yaw_noise[k])), quat)
            self._from_mat[k] = False
        t_capture, t_receive = self._t[k].tolist()
        return MocapSample(
            self.body,
            t_capture,
            t_receive,
            self._pos[k].copy(),
            quat.copy(),
            bool(self._tracked[k]),
        )

    def ready(self, t: float) -> list[MocapSample]:
        """Frames whose delivery time has come by ``t``, oldest first."""
        n, head = self._delivered(t), self._head
        self._head += n
        return [self._sample(head + i) for i in range(n)]

    def newest(self, t: float) -> MocapSample | None:
        """The newest frame delivered by ``t`` (None: none delivered since the last call); the
        older ones are dropped, as a source that keeps the newest frame does."""
        n = self._delivered(t)
        if not n:
            return None
        self._head += n
        return self._sample(self._head - 1)


def _as_slice(rows: list[int]) -> slice | list[int]:
    """``rows`` (increasing) as a slice when evenly spaced, as a mocap slower than the control
    rate takes them: a view instead of a copy per array."""
    first, n = rows[0], len(rows)
    step = rows[1] - first if n > 1 else 1
    if rows[-1] - first == step * (n - 1) and rows == list(range(first, rows[-1] + 1, step)):
        return slice(first, rows[-1] + 1, step)
    return rows


#: The onboard config file's section of the simulated mocap stream (docs/onboard.md).
SECTION = "sim_mocap"


@dataclass(frozen=True)
class MocapStreamConfig(SimMocapConfig):
    """The simulated robot's mocap stream: degradation, body name, on/off and seed."""

    body: str = "trunk"
    enabled: bool = True
    seed: int = bounded(0, 0, 2**32 - 1)


def load_stream_config(data: Mapping[str, Any], source: str) -> MocapStreamConfig:
    """The ``sim_mocap`` section of an onboard config file (``data``: the whole file's mapping).

    Raises ConfigError naming ``source`` and the dotted key.
    """
    cfg = load_section(data.get(SECTION) or {}, MocapStreamConfig, source, SECTION)
    try:
        validate_name(cfg.body, "mocap body name")
    except ValueError as exc:
        raise ConfigError(source, f"{SECTION}.body", str(exc)) from None
    return cfg


class MocapStream:
    """Publishes a simulated body pose as mocap stream ``salamander/<id>/mocap/<body>``.

    Attached to the onboard service (:class:`onboard.service.Attachment`): ticked after each
    control period's sensing, so the stream follows the simulation step by step in lockstep and
    in real time alike. Frames go out sealed by the service's sender and are recorded as
    ``/pose`` in its log. An untracked frame repeats the last tracked pose with ``tracked`` false.
    """

    def __init__(self, cfg: MocapStreamConfig, true_pose: Callable[[], Pose]) -> None:
        """``true_pose``: the simulated body's pose now (``t`` on the simulation clock)."""
        self.cfg = cfg
        self._true_pose = true_pose
        self._mock = MocapMock(cfg, np.random.default_rng(cfg.seed), cfg.body)
        self._last: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self._out: ServiceOutputs | None = None
        self._publish: Callable[[bytes], None] | None = None

    def start(self, out: ServiceOutputs) -> None:
        """Declare the mocap key on the service's link."""
        self._out = out
        self._publish = out.publisher(mocap_key(out.robot_id, self.cfg.body))

    def tick(self, _now: float) -> None:
        """Capture the true pose if a frame is due; publish the frames whose latency has passed."""
        out = self._out
        if out is None:
            raise RuntimeError("MocapStream.tick() before start(): attach it to a started service")
        pose = self._true_pose()
        self._mock.capture(pose.t, pose)
        frames = self._mock.ready(pose.t)
        if not frames:
            return
        wall = out.wall_ns()
        body = self.cfg.body
        for f in frames:
            if f.tracked:
                self._last = (tuple(map(float, f.position)), tuple(map(float, f.quaternion)))
            position, quaternion = self._last or ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
            capture_ns = max(wall - round((pose.t - f.t_capture) * 1e9), 0)
            msg = MocapPose(body, position, quaternion, capture_ns, f.tracked)  # type: ignore[arg-type]
            out.send(self._publish, msg)
            out.record(
                "/pose",
                {
                    "body": body,
                    "t_sim": f.t_capture,
                    "position": position,
                    "quaternion": quaternion,
                    "capture_ns": capture_ns,
                    "tracked": f.tracked,
                },
            )
