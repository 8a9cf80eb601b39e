"""Writing calibration files: validated, atomic (temp file + ``os.replace``), diffed, previous kept.

The file's schema and reader are :mod:`hal.calibration` (the onboard and the offboard read it).

A write never leaves a half-written file: the new text is validated by loading it back, written
to a temporary file in the same directory, flushed to disk and renamed over the old one. The old
file is kept beside it as ``<name>.yaml.prev`` (replaced atomically too) so a bad calibration can
be undone with one ``mv``.
"""

from __future__ import annotations

import dataclasses
import datetime
import difflib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hal.calibration import SECTIONS, CalibrationFile, from_dict, load_calibration

HEADER = (
    "# Calibration of one robot, written by `salamander calibrate` (docs/calibration.md).\n"
    "# Edit only by re-running the procedure; the previous version is kept as <name>.prev.\n"
)


def tool_version() -> str:
    """Version of the installed stack, recorded in every file written."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("salamander-stack")
    except PackageNotFoundError:
        return "unknown"


def now_iso() -> str:
    """The current UTC time as an ISO 8601 string (seconds)."""
    return datetime.datetime.now(datetime.UTC).replace(microsecond=0).isoformat()


def to_dict(cal: CalibrationFile) -> dict[str, Any]:
    """Plain mapping for YAML (sections that are None are left out)."""

    def plain(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            return {
                f.name: plain(getattr(obj, f.name))
                for f in dataclasses.fields(obj)
                if getattr(obj, f.name) is not None
            }
        if isinstance(obj, dict):
            return {str(k): plain(v) for k, v in obj.items()}
        if isinstance(obj, list | tuple):
            return [plain(v) for v in obj]
        if isinstance(obj, float):
            return float(f"{obj:.9g}")
        return obj

    return plain(cal)


def with_section(
    current: CalibrationFile | None, robot_id: str, name: str, section: Any
) -> CalibrationFile:
    """``current`` (or a new file) with section ``name`` replaced and the header refreshed."""
    if name not in SECTIONS:
        raise ValueError(f"unknown calibration section {name!r}; sections: {', '.join(SECTIONS)}")
    base = current or CalibrationFile(robot_id=robot_id, date=now_iso())
    if base.robot_id != robot_id:
        raise ValueError(
            f"calibration file is for robot {base.robot_id!r}, not {robot_id!r}; "
            "pass the matching --robot or another --out"
        )
    return dataclasses.replace(base, date=now_iso(), tool_version=tool_version(), **{name: section})


@dataclass(frozen=True)
class WriteResult:
    """What a write did: the unified diff against the old file and where the old file went."""

    path: Path
    diff: str
    backup: Path | None


def previous_path(path: str | Path) -> Path:
    """Where the previous version of ``path`` is kept."""
    p = Path(path)
    return p.with_name(p.name + ".prev")


def render(cal: CalibrationFile) -> str:
    """The YAML text of ``cal`` (with the header comment)."""
    return HEADER + yaml.safe_dump(to_dict(cal), sort_keys=False, default_flow_style=None)


def read_existing(
    path: str | Path, joint_names: tuple[str, ...] | None = None
) -> CalibrationFile | None:
    """The validated calibration at ``path``, or None if there is no file yet."""
    p = Path(path)
    return load_calibration(p, joint_names) if p.exists() else None


def diff(old_text: str, new_text: str, path: str | Path) -> str:
    """Unified diff of two versions of the file at ``path`` ("" when equal)."""
    lines = difflib.unified_diff(
        old_text.splitlines(keepends=True),
        new_text.splitlines(keepends=True),
        fromfile=f"{path} (previous)",
        tofile=f"{path} (new)",
    )
    return "".join(lines)


def _atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_calibration(
    path: str | Path, cal: CalibrationFile, joint_names: tuple[str, ...] | None = None
) -> WriteResult:
    """Validate ``cal``, keep the old file as ``.prev``, atomically write the new one; return the diff."""
    p = Path(path)
    text = render(cal)
    # Validate exactly what will be on disk, so a written file always loads.
    from_dict(yaml.safe_load(text), str(p), joint_names)
    p.parent.mkdir(parents=True, exist_ok=True)
    old_text = p.read_text() if p.exists() else ""
    backup = None
    if p.exists():
        backup = previous_path(p)
        _atomic_write_text(backup, old_text)
    _atomic_write_text(p, text)
    return WriteResult(p, diff(old_text, text, p), backup)
