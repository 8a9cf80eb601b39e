"""Zenoh key expressions of one robot: ``salamander/<robot_id>/<topic>``."""

from __future__ import annotations

import re

PREFIX = "salamander"
_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")


def validate_name(value: str, what: str = "robot id") -> str:
    """Return ``value`` if it is 1-64 chars of ``A-Z a-z 0-9 _ -``; otherwise raise ValueError."""
    if not isinstance(value, str) or _NAME.fullmatch(value) is None:
        raise ValueError(
            f"invalid {what} {value!r}: use 1-64 characters from A-Z, a-z, 0-9, '_' and '-' "
            "(no '/', '*', '$', '?', '#' or spaces, which are special in key expressions)"
        )
    return value


def robot_root(robot_id: str) -> str:
    """``salamander/<robot_id>``: the root under which all of one robot's keys live."""
    return f"{PREFIX}/{validate_name(robot_id)}"


def cmd_key(robot_id: str) -> str:
    """Commands, offboard -> onboard."""
    return f"{robot_root(robot_id)}/cmd"


def state_key(robot_id: str) -> str:
    """Onboard state (>= 50 Hz), onboard -> anyone."""
    return f"{robot_root(robot_id)}/state"


def heartbeat_key(robot_id: str, role: str) -> str:
    """Heartbeat of ``role`` (``onboard`` or ``offboard``)."""
    if role not in ("onboard", "offboard"):
        raise ValueError(f"invalid heartbeat role {role!r}: use 'onboard' or 'offboard'")
    return f"{robot_root(robot_id)}/heartbeat/{role}"


def estop_key(robot_id: str) -> str:
    """E-stop and reset requests, anyone -> onboard."""
    return f"{robot_root(robot_id)}/estop"


def mocap_key(robot_id: str, body: str) -> str:
    """Mocap pose of rigid body ``body`` (the simulator publishes ``trunk``)."""
    return f"{robot_root(robot_id)}/mocap/{validate_name(body, 'mocap body name')}"


def mocap_wildcard(robot_id: str) -> str:
    """Subscription key for every mocap body of the robot."""
    return f"{robot_root(robot_id)}/mocap/*"
