"""The per-robot calibration file ``calibration/robots/<robot_id>.yaml``: its schema and its reader.

Calibration is data, read where it is used: the onboard gives its bus driver the ``joints``
section (:func:`joint_mapping`), the offboard turns the ``mocap`` section into the trunk offset of
its mocap source. The procedures that measure it and the writer live in ``calibration/``.
Every section records the procedure that produced it and when. Loading goes through
:mod:`typedconfig`, so an unknown key, a wrong type or an out-of-range value is a
:class:`~typedconfig.ConfigError` naming the file and the dotted key.

Sections (all optional, so each procedure can write its own):

- ``joints``: per joint, ``offset_rad`` and ``direction``; a servo reads
  ``direction * true_angle + offset_rad``.
- ``mocap``: pose of the trunk frame in the rigid-body frame (the offboard ``TrunkOffset``
  convention: ``trunk = body * offset``): ``translation`` (m), ``yaw_rad`` and the same rotation
  as ``quaternion`` (w, x, y, z).
- ``turning``: measured turns per command and a model of curvature (1/m, positive = left turn,
  counter-clockwise) linear in stride difference (left - right, m) and spine offset (rad), from
  which eq. 13's spine offset for a wanted radius follows.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from typedconfig import ConfigError, bounded, load_section, read_yaml

SCHEMA_VERSION = 1
#: Where the calibration procedures write the files (data of the ``calibration`` package).
CALIBRATION_DIR = Path(__file__).resolve().parents[1] / "calibration" / "robots"


def _check_date(value: str) -> None:
    try:
        datetime.datetime.fromisoformat(value)
    except ValueError:
        raise ValueError(
            f"date {value!r} is not ISO 8601 (e.g. 2025-01-31T12:00:00+00:00)"
        ) from None


@dataclass(frozen=True)
class JointCalibration:
    """One servo: reading = direction * true_angle + offset_rad."""

    offset_rad: float = bounded(0.0, -0.6, 0.6)
    direction: int = bounded(1, -1, 1)

    def __post_init__(self) -> None:
        if self.direction not in (-1, 1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction}")


@dataclass(frozen=True)
class JointsSection:
    """Joint zero offsets and directions, by joint name."""

    procedure: str
    date: str
    joints: dict[str, JointCalibration]
    max_residual_rad: float = bounded(0.0, 0.0, 0.1)

    def __post_init__(self) -> None:
        _check_date(self.date)


@dataclass(frozen=True)
class MocapSection:
    """Pose of the trunk frame in the mocap rigid-body frame (``TrunkOffset`` convention)."""

    procedure: str
    date: str
    translation: list[float] = bounded([0.0, 0.0, 0.0], -0.5, 0.5)
    yaw_rad: float = bounded(0.0, -math.pi, math.pi)
    quaternion: list[float] = bounded([1.0, 0.0, 0.0, 0.0], -1.0, 1.0)
    yaw_spread_rad: float = bounded(0.0, 0.0, 1.0)
    walk_distance_m: float = bounded(0.0, 0.0, 100.0)

    def __post_init__(self) -> None:
        _check_date(self.date)
        if len(self.translation) != 3:
            raise ValueError(f"translation needs 3 numbers (x, y, z in m), got {self.translation}")
        if len(self.quaternion) != 4:
            raise ValueError(f"quaternion needs 4 numbers (w, x, y, z), got {self.quaternion}")
        norm = math.sqrt(sum(v * v for v in self.quaternion))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"quaternion must have unit norm, got norm {norm:.6f}")


@dataclass(frozen=True)
class TurnRow:
    """One measured turn: the command, and the circle walked after the transient."""

    left_m: float = bounded(0.0, -0.2, 0.2)
    right_m: float = bounded(0.0, -0.2, 0.2)
    spine_rad: float = bounded(0.0, -0.6, 0.6)
    curvature_per_m: float = bounded(0.0, -20.0, 20.0)
    radius_m: float = bounded(1e9, 0.0, 1e9)
    yaw_rate_rad_s: float = bounded(0.0, -5.0, 5.0)
    speed_mps: float = bounded(0.0, 0.0, 2.0)
    fit_rms_m: float = bounded(0.0, 0.0, 1.0)
    seconds: float = bounded(0.0, 0.0, 3600.0)

    @property
    def stride_difference_m(self) -> float:
        """left - right (m); positive turns right."""
        return self.left_m - self.right_m


@dataclass(frozen=True)
class TurningModel:
    """curvature (1/m) = curvature0 + per_stride_difference * (left - right) + per_spine * spine."""

    curvature0: float = bounded(0.0, -5.0, 5.0)
    per_stride_difference: float = bounded(0.0, -1000.0, 1000.0)
    per_spine: float = bounded(0.0, -100.0, 100.0)
    mean_stride_m: float = bounded(0.06, -0.2, 0.2)
    max_relative_error: float = bounded(0.0, 0.0, 10.0)


@dataclass(frozen=True)
class TurningSection:
    """The spine-offset / stride-difference vs turning table and its fitted model."""

    procedure: str
    date: str
    rows: list[TurnRow]
    model: TurningModel

    def __post_init__(self) -> None:
        _check_date(self.date)


@dataclass(frozen=True)
class CalibrationFile:
    """A robot's calibration file; each section is written by its own procedure."""

    robot_id: str
    date: str
    tool_version: str = "unknown"
    schema_version: int = bounded(SCHEMA_VERSION, SCHEMA_VERSION, SCHEMA_VERSION)
    joints: JointsSection | None = None
    mocap: MocapSection | None = None
    turning: TurningSection | None = None

    def __post_init__(self) -> None:
        _check_date(self.date)


SECTIONS = ("joints", "mocap", "turning")
_SECTION_CLASSES: dict[str, type] = {
    "joints": JointsSection,
    "mocap": MocapSection,
    "turning": TurningSection,
}


def default_path(robot_id: str) -> Path:
    """Where the calibration file of ``robot_id`` lives in the repository."""
    return CALIBRATION_DIR / f"{robot_id}.yaml"


def from_dict(
    data: dict[str, Any], source: str, joint_names: tuple[str, ...] | None = None
) -> CalibrationFile:
    """Validate a parsed mapping; with ``joint_names``, joint keys must be the robot's joints."""
    if not isinstance(data, dict):
        raise ConfigError(source, "", f"top level must be a mapping, got {type(data).__name__}")
    # Sections are loaded one by one: through an optional field, typedconfig would report only
    # the section name, not the dotted key inside it.
    header = {k: v for k, v in data.items() if k not in SECTIONS}
    sections = {
        name: load_section(data[name], cls, source, name)
        for name, cls in _SECTION_CLASSES.items()
        if data.get(name) is not None
    }
    cal = dataclasses.replace(load_section(header, CalibrationFile, source), **sections)
    if joint_names is not None and cal.joints is not None:
        for name in cal.joints.joints:
            if name not in joint_names:
                raise ConfigError(
                    source,
                    f"joints.joints.{name}",
                    f"unknown joint; known joints: {', '.join(joint_names)}",
                )
    return cal


def load_calibration(
    path: str | Path, joint_names: tuple[str, ...] | None = None
) -> CalibrationFile:
    """Load and validate a calibration file (errors name the file and the key)."""
    return from_dict(read_yaml(path), str(path), joint_names)


def read_calibration(
    robot_id: str, joint_names: tuple[str, ...] | None = None, path: str | Path | None = None
) -> CalibrationFile | None:
    """The robot's calibration: ``path``, else the default file when it exists (None without one).

    An explicitly given file must exist; errors name the file and the key.
    """
    file = Path(path) if path is not None else default_path(robot_id)
    if not file.is_file():
        if path is not None:
            raise ConfigError(str(file), "", "calibration file not found (check the path)")
        return None
    cal = load_calibration(file, joint_names)
    if cal.robot_id != robot_id:
        raise ConfigError(
            str(file),
            "robot_id",
            f"the file calibrates robot {cal.robot_id!r}, not {robot_id!r}; give that robot's file",
        )
    return cal


def joint_mapping(cal: CalibrationFile | None) -> dict[str, dict[str, float]]:
    """``{joint: {"direction", "offset"}}`` for a bus driver ({} without a joints section)."""
    if cal is None or cal.joints is None:
        return {}
    return {
        name: {"direction": j.direction, "offset": j.offset_rad}
        for name, j in cal.joints.joints.items()
    }
