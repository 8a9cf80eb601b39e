"""The simulated mocap: a mock of the trunk pose (rate, noise, latency, dropouts) and its stream.

:class:`MocapMock` is pure (time is an argument, randomness an injected
``numpy.random.Generator``); `salamander eval` and training use it directly. :class:`MocapStream`
publishes it the way a motion-capture system would, beside the onboard service of a simulated
robot (`salamander onboard --driver mujoco` attaches it), so the offboard's ``sim`` mocap source
sees the same kind of measurement as eval and training.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hal.rotations import quat_from_yaw, quat_mul
from hal.types import MocapSample, Pose
from typedconfig import ConfigError, bounded, load_section
from wire.protocol import MocapPose, mocap_key
from wire.protocol.keys import validate_name

if TYPE_CHECKING:
    from onboard.service import ServiceOutputs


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
    """

    def __init__(self, cfg: SimMocapConfig, rng: np.random.Generator, body: str = "trunk") -> None:
        self.cfg = cfg
        self.rng = rng
        self.body = body
        self._next_capture = 0.0
        self._queue: deque[MocapSample] = deque()

    def reset(self, t: float = 0.0) -> None:
        """Forget queued frames; the next capture is at ``t``."""
        self._queue.clear()
        self._next_capture = t

    def due(self, t: float) -> bool:
        """Whether :meth:`capture` at time ``t`` would take a frame (callers can skip the pose)."""
        return t + 1e-12 >= self._next_capture

    def capture(self, t: float, pose: Pose) -> None:
        """Offer the true pose at time ``t``; it is captured if a frame is due."""
        if not self.due(t):
            return
        self._next_capture = max(self._next_capture + 1.0 / self.cfg.rate_hz, t)
        cfg = self.cfg
        tracked = not (cfg.dropout_prob > 0.0 and self.rng.random() < cfg.dropout_prob)
        pos = np.array(pose.position, float) + np.array([cfg.world_x_m, cfg.world_y_m, 0.0])
        quat = np.array(pose.quaternion, float)
        if cfg.noise_m > 0.0:
            pos = pos + self.rng.normal(0.0, cfg.noise_m, 3)
        if cfg.noise_rad > 0.0:
            quat = quat_mul(quat_from_yaw(float(self.rng.normal(0.0, cfg.noise_rad))), quat)
        self._queue.append(MocapSample(self.body, t, t + cfg.latency_s, pos, quat, tracked))

    def ready(self, t: float) -> list[MocapSample]:
        """Frames whose delivery time has come by ``t``, oldest first."""
        out = []
        while self._queue and self._queue[0].t_receive <= t + 1e-12:
            out.append(self._queue.popleft())
        return out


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
