"""Path tracking state shared by eval, training and the offboard service.

Composes the path manager (sliding window, eq. 2-3), the observation builder (eq. 2-5) and the
reward (eq. 7) for one path, so every user gets the same observation from the same pose.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from offboard.geometry import Pose2D
from offboard.observation import ObservationBuilder
from offboard.path_manager import PathManager
from offboard.paths import Path2D
from offboard.reward import Reward

if TYPE_CHECKING:
    from offboard.config import HighLevelConfig
    from offboard.controllers.base import Controller


@dataclass(frozen=True)
class TrackingStep:
    """What one high-level step sees: window (robot frame), observation, reward, progress, and
    the pose's signed cross-track error (m, left +) on the segments around the window's first
    point (:meth:`~offboard.paths.Path2D.project_near`)."""

    window_robot: np.ndarray
    observation: np.ndarray
    reward: float
    advanced: int
    index: int
    completed: bool
    cross_track: float


class PathTracker:
    """Sliding window + observation + reward for one path, updated from a pose."""

    def __init__(
        self,
        path: Path2D,
        cfg: HighLevelConfig,
        integral: bool | None = None,
        version: int | None = None,
    ) -> None:
        self.path = path
        self.cfg = cfg
        self.manager = PathManager(path, cfg.window)
        obs_cfg = cfg.observation
        if integral is not None and integral != obs_cfg.integral:
            obs_cfg = replace(obs_cfg, integral=integral)
        if version is not None and version != obs_cfg.version:
            obs_cfg = replace(obs_cfg, version=version)
        self.observation = ObservationBuilder(obs_cfg, cfg.window.n)
        self.reward = Reward(cfg.reward, cfg.window.n)

    @classmethod
    def for_controller(
        cls,
        path: Path2D,
        cfg: HighLevelConfig,
        controller: Controller,
        integral: bool | None = None,
    ) -> PathTracker:
        """The tracker whose observation ``controller`` was built for.

        A learned policy declares its observation (:attr:`Controller.observation_integral`,
        :attr:`Controller.observation_version`); classical controllers declare none and get the
        config's observation. ``integral``, if given, overrides the controller's.
        """
        wants = controller.observation_integral if integral is None else integral
        return cls(path, cfg, wants, controller.observation_version)

    def reset(self) -> None:
        """Back to the start of the path; integral sums cleared."""
        self.manager.reset()
        self.observation.reset()

    def step(self, pose: Pose2D) -> TrackingStep:
        """Advance the window for ``pose`` and build the observation and reward."""
        manager = self.manager
        advanced = manager.update(pose)
        flat = manager.window_robot_flat(pose)
        window = np.array(flat).reshape(-1, 2)
        e = self.path.project_near((pose.x, pose.y), manager.index).cross_track
        obs = self.observation.build_flat(flat, advanced, e)
        return TrackingStep(
            window, obs, self.reward.of_flat(flat), advanced, manager.index, manager.completed, e
        )
