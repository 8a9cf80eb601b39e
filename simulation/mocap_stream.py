"""A mocap mock from the simulated trunk pose: rate, noise, latency and dropouts (pure).

Used by the onboard service (publishing the ``sim`` mocap stream), `salamander eval` and training,
so all three see the same kind of measurement. Time is an argument; randomness is an injected
``numpy.random.Generator``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hal.rotations import quat_from_yaw, quat_mul
from hal.types import MocapSample, Pose
from typedconfig import bounded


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
