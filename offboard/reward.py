"""The high-level reward, paper eq. 7: r = -sum_i k_i (x_i^2 + w y_i^2) over the robot-frame window.

w (``lateral_weight``) is 1 in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from typedconfig import ConfigError, bounded


@dataclass(frozen=True)
class RewardConfig:
    """Eq. 7 weights k_i: an explicit list (``weights``) or ``k1 * decay**(i-1)`` when it is empty.

    ``lateral_weight`` w multiplies the y terms, r = -sum k_i (x_i^2 + w y_i^2); w = 1 is the paper's
    eq. 7 (docs/training.md says why the shipped policies use more).
    """

    weights: list[float] = field(default_factory=list, metadata={"lo": 0.0, "hi": None})
    k1: float = bounded(1.0, 1e-9, 1e6)
    decay: float = bounded(0.7, 1e-6, 1.0)
    lateral_weight: float = bounded(1.0, 1e-6, 1e6)


def reward_weights(cfg: RewardConfig, n_points: int, source: str = "reward") -> np.ndarray:
    """The weights k_1..k_n (n,): positive and non-increasing; a ConfigError names a bad one."""
    if cfg.weights:
        k = np.array(cfg.weights, dtype=float)
        if len(k) != n_points:
            raise ConfigError(
                source, "weights", f"needs one weight per window point: {n_points}, got {len(k)}"
            )
    else:
        k = cfg.k1 * cfg.decay ** np.arange(n_points, dtype=float)
    for i, ki in enumerate(k):
        if not (np.isfinite(ki) and ki > 0.0):
            raise ConfigError(source, f"weights[{i}]", f"must be finite and > 0, got {ki!r}")
        if i and ki > k[i - 1]:
            raise ConfigError(
                source,
                f"weights[{i}]",
                f"must not exceed weights[{i - 1}] = {k[i - 1]!r} (far points weigh less)",
            )
    k.setflags(write=False)
    return k


class Reward:
    """Eq. 7 with the validated weights of ``cfg`` for a window of ``n_points``."""

    def __init__(self, cfg: RewardConfig | None = None, n_points: int = 5) -> None:
        cfg = cfg if cfg is not None else RewardConfig()
        self.weights = reward_weights(cfg, n_points)
        self._k = self.weights.tolist()
        self._lateral = float(cfg.lateral_weight)

    def __call__(self, window_robot: np.ndarray) -> float:
        """The reward (<= 0) of the robot-frame window (n, 2)."""
        w = np.asarray(window_robot, dtype=float)
        if w.shape != (len(self._k), 2):
            raise ValueError(f"window must have shape ({len(self._k)}, 2), got {w.shape}")
        return self.of_flat(w.ravel().tolist())

    def of_flat(self, flat: list[float]) -> float:
        """:meth:`__call__` on the window as the flat list x1, y1, ..., xn, yn of floats."""
        # Plain floats: on a 5-point window numpy's per-call overhead is most of the cost.
        total, lateral = 0.0, self._lateral
        for i, k in enumerate(self._k):
            x, y = flat[2 * i], flat[2 * i + 1]
            total += k * (x * x + lateral * (y * y))
        return -total
