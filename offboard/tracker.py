"""Path tracking state shared by eval, training and the offboard service.

Composes the path manager (sliding window, eq. 2-3), the observation builder (eq. 2-5) and the
reward (eq. 7) for one path, so every user gets the same observation from the same pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from offboard.geometry import Pose2D
from offboard.observation import ObservationBuilder
from offboard.path_manager import PathManager
from offboard.paths import Path2D
from offboard.reward import Reward

if TYPE_CHECKING:
    from offboard.config import HighLevelConfig


@dataclass(frozen=True)
class TrackingStep:
    """What one high-level step sees: window (robot frame), observation, reward, progress."""

    window_robot: np.ndarray
    observation: np.ndarray
    reward: float
    advanced: int
    index: int
    completed: bool


class PathTracker:
    """Sliding window + observation + reward for one path, updated from a pose."""

    def __init__(self, path: Path2D, cfg: HighLevelConfig, integral: bool | None = None) -> None:
        self.path = path
        self.cfg = cfg
        self.manager = PathManager(path, cfg.window)
        obs_cfg = cfg.observation
        if integral is not None and integral != obs_cfg.integral:
            from dataclasses import replace

            obs_cfg = replace(obs_cfg, integral=integral)
        self.observation = ObservationBuilder(obs_cfg, cfg.window.n)
        self.reward = Reward(cfg.reward, cfg.window.n)

    def reset(self) -> None:
        """Back to the start of the path; integral sums cleared."""
        self.manager.reset()
        self.observation.reset()

    def step(self, pose: Pose2D) -> TrackingStep:
        """Advance the window for ``pose`` and build the observation and reward."""
        advanced = self.manager.update(pose)
        window = self.manager.window_robot(pose)
        obs = self.observation.build(window, advanced)
        return TrackingStep(
            window, obs, self.reward(window), advanced, self.manager.index, self.manager.completed
        )
