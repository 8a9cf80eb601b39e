"""A replay buffer that also stores every transition mirrored about the robot's sagittal plane.

The robot, the gait and eq. 7 are left-right symmetric: reflecting the scene (y -> -y) maps a
transition to another valid one, with the window's y coordinates (and the integral sum of y1)
negated, l_left and l_right swapped and the spine offset negated, and the same reward. Storing
both halves the data needed and keeps the learned policy symmetric.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer

from offboard import observation
from offboard.observation import ObservationConfig


def mirror_indices(n_points: int, integral: bool, version: int = 2) -> list[int]:
    """Observation entries that change sign in the mirror: y1..yn and, with IC, the lateral sum
    (sum_y1 in observation version 2, sum_ey in 3)."""
    cfg = ObservationConfig(integral=integral, version=version)
    return observation.mirror_indices(cfg, n_points)


def mirror_observation(obs: np.ndarray, y_indices: Sequence[int]) -> np.ndarray:
    """A copy of ``obs`` (..., size) with the y entries negated."""
    out = np.array(obs, copy=True)
    out[..., list(y_indices)] *= -1.0
    return out


def mirror_action(action: np.ndarray) -> np.ndarray:
    """Normalized (l_left, l_right, phi) in [-1, 1] -> (l_right, l_left, -phi)."""
    a = np.asarray(action)
    return np.stack((a[..., 1], a[..., 0], -a[..., 2]), axis=-1)


class MirroredReplayBuffer(ReplayBuffer):
    """SB3 ReplayBuffer that adds the mirrored copy of each transition (see the module doc)."""

    def __init__(self, *args: Any, mirror_y: Sequence[int] = (), **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.mirror_y = list(mirror_y)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store the transition and its mirror image."""
        super().add(obs, next_obs, action, reward, done, infos)
        super().add(
            mirror_observation(obs, self.mirror_y),
            mirror_observation(next_obs, self.mirror_y),
            mirror_action(np.asarray(action).reshape(self.n_envs, self.action_dim)),
            reward,
            done,
            infos,
        )
