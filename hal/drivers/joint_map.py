"""Joint <-> motor frame mapping shared by the bus drivers: ``motor = direction * joint + offset``.

Pure: built once from a calibration mapping, applied to whole joint vectors each tick.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hal.robot import DESCRIPTION_DIR, RobotDescription
from typedconfig import ConfigError


def buses_file(robot: RobotDescription) -> Path:
    """The robot's bus configuration (``buses.yaml`` beside its robot.yaml)."""
    own = robot.directory / "buses.yaml"
    return own if own.is_file() else DESCRIPTION_DIR / "salamander" / "buses.yaml"


def _entry(value: Any, key: str) -> float | None:
    if isinstance(value, Mapping):
        return value.get(key)
    return getattr(value, key, None)


class JointMap:
    """Per-joint direction (+1/-1) and zero offset (rad, in the motor frame)."""

    def __init__(
        self, joint_names: tuple[str, ...], calibration: Mapping[str, Any] | None = None
    ) -> None:
        n = len(joint_names)
        self.direction = np.ones(n)
        self.offset = np.zeros(n)
        for name, value in (calibration or {}).items():
            if name not in joint_names:
                raise ConfigError("calibration", name, f"no joint named {name!r} in robot.yaml")
            i = joint_names.index(name)
            direction = _entry(value, "direction")
            offset = _entry(value, "offset")
            if direction is not None:
                if direction not in (1, -1):
                    raise ConfigError(
                        "calibration", f"{name}.direction", f"must be 1 or -1, got {direction!r}"
                    )
                self.direction[i] = float(direction)
            if offset is not None:
                if not np.isfinite(offset) or abs(offset) > np.pi:
                    raise ConfigError(
                        "calibration",
                        f"{name}.offset",
                        f"{offset!r} out of range; allowed [-pi, pi] rad",
                    )
                self.offset[i] = float(offset)

    def to_motor(self, joint: np.ndarray) -> np.ndarray:
        """Joint positions (rad) to motor positions (rad)."""
        return self.direction * np.asarray(joint) + self.offset

    def to_joint(self, motor: np.ndarray) -> np.ndarray:
        """Motor positions (rad) to joint positions (rad)."""
        return self.direction * (np.asarray(motor) - self.offset)

    def motor_range(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest motor positions (rad) that joint limits [lower, upper] map to."""
        a, b = self.to_motor(lower), self.to_motor(upper)
        return np.minimum(a, b), np.maximum(a, b)

    def velocity_to_joint(self, motor_velocity: np.ndarray) -> np.ndarray:
        """Motor velocities to joint velocities (the offset does not apply)."""
        return self.direction * np.asarray(motor_velocity)
