"""The robot description: robot.yaml (joints, ids, limits) checked against the MJCF model.

This is the single source of joint names, servo ids, limits and kinematics for every layer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from typedconfig import ConfigError, bounded, choice, load_section, read_yaml

DESCRIPTION_DIR = Path(__file__).resolve().parent / "description"
DEFAULT_ROBOT = "salamander"


@dataclass(frozen=True)
class JointSpec:
    """One joint: name (as in the MJCF), servo id, limits (rad) and max speed (rad/s)."""

    name: str
    servo_id: int = bounded(0, 0, 253)
    lower: float = bounded(0.0, -6.3, 6.3)
    upper: float = bounded(0.0, -6.3, 6.3)
    max_speed: float = bounded(4.0, 0.01, 50.0)

    def __post_init__(self) -> None:
        if self.lower >= self.upper:
            raise ValueError(
                f"joint {self.name}: lower ({self.lower}) must be below upper ({self.upper})"
            )


@dataclass(frozen=True)
class LegSpec:
    """One leg: its four joints from the girdle outwards, foot and shoulder sites, body side."""

    joints: list[str]
    foot_site: str
    base_site: str
    side: str = choice("left", ("left", "right"))


@dataclass(frozen=True)
class RobotFile:
    """Schema of robot.yaml."""

    robot_id: str
    model: str
    joints: list[JointSpec]
    spine: list[str]
    legs: dict[str, LegSpec]
    scene: str = "scene.xml"
    trunk_body: str = "trunk"
    trunk_site: str = "trunk"
    keyframe: str = "home"
    locomotion: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RobotDescription:
    """A loaded, cross-checked robot description."""

    directory: Path
    spec: RobotFile
    source: str

    @property
    def robot_id(self) -> str:
        """The robot's identifier (names calibration files and zenoh keys)."""
        return self.spec.robot_id

    @property
    def joint_names(self) -> tuple[str, ...]:
        """All actuated joints, in the order of every joint vector in the stack."""
        return tuple(j.name for j in self.spec.joints)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad), in joint order."""
        return np.array([j.lower for j in self.spec.joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad), in joint order."""
        return np.array([j.upper for j in self.spec.joints])

    @property
    def max_speed(self) -> np.ndarray:
        """Maximum joint speeds (rad/s) for the rate clamp, in joint order."""
        return np.array([j.max_speed for j in self.spec.joints])

    @property
    def servo_ids(self) -> tuple[int, ...]:
        """Bus ids in joint order."""
        return tuple(j.servo_id for j in self.spec.joints)

    @property
    def model_path(self) -> Path:
        """The MJCF of the robot alone."""
        return self.directory / self.spec.model

    @property
    def scene_path(self) -> Path:
        """The MJCF of the robot with its floor."""
        return self.directory / self.spec.scene

    def index(self, joint: str) -> int:
        """Index of ``joint`` in joint vectors."""
        try:
            return self.joint_names.index(joint)
        except ValueError:
            raise ConfigError(self.source, "joints", f"no joint named {joint!r}") from None

    def load_model(self, scene: bool = True) -> Any:
        """Compile the MJCF (scene or robot alone) with the YAML joint limits applied."""
        import mujoco

        path = self.scene_path if scene else self.model_path
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise ConfigError(str(path), "", f"MJCF does not compile: {exc}") from exc
        _check_against_model(self, model, path)
        for j in self.spec.joints:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.name)
            model.jnt_limited[jid] = 1
            model.jnt_range[jid] = (j.lower, j.upper)
            aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, j.name)
            model.actuator_ctrllimited[aid] = 1
            model.actuator_ctrlrange[aid] = (j.lower, j.upper)
        return model

    def home_qpos(self, model: Any) -> np.ndarray:
        """Joint positions of the home keyframe, in joint order."""
        import mujoco

        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, self.spec.keyframe)
        qpos = model.key_qpos[key]
        return np.array([qpos[model.jnt_qposadr[_joint_id(model, n)]] for n in self.joint_names])


def _joint_id(model: Any, name: str) -> int:
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)


def _check_against_model(desc: RobotDescription, model: Any, path: Path) -> None:
    import mujoco

    def names(kind: Any, count: int) -> list[str]:
        return [mujoco.mj_id2name(model, kind, i) for i in range(count)]

    hinge = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i)
        for i in range(model.njnt)
        if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    yaml_names = list(desc.joint_names)
    missing = [n for n in yaml_names if n not in hinge]
    extra = [n for n in hinge if n not in yaml_names]
    if missing or extra:
        raise ConfigError(
            desc.source,
            "joints",
            f"joint names do not match {desc.model_path}: in robot.yaml only {missing or '[]'}, "
            f"in the MJCF only {extra or '[]'}",
        )
    actuators = names(mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)
    if sorted(actuators) != sorted(yaml_names):
        raise ConfigError(
            desc.source, "joints", f"{path} must have one actuator named after each joint"
        )
    sites = set(names(mujoco.mjtObj.mjOBJ_SITE, model.nsite))
    for leg, spec in desc.spec.legs.items():
        for site in (spec.foot_site, spec.base_site):
            if site not in sites:
                raise ConfigError(desc.source, f"legs.{leg}", f"site {site!r} not found in {path}")
    if desc.spec.trunk_site not in sites:
        raise ConfigError(desc.source, "trunk_site", f"site {desc.spec.trunk_site!r} not in {path}")
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, desc.spec.keyframe) < 0:
        raise ConfigError(desc.source, "keyframe", f"keyframe {desc.spec.keyframe!r} not in {path}")


def load_robot(robot: str | Path = DEFAULT_ROBOT) -> RobotDescription:
    """Load a robot by name (a folder under hal/description) or by path to its robot.yaml."""
    p = Path(robot)
    if p.suffix in (".yaml", ".yml"):
        path = p
    elif len(p.parts) > 1 or p.is_absolute():
        path = p / "robot.yaml"
    else:
        path = DESCRIPTION_DIR / str(robot) / "robot.yaml"
        if not path.is_file():
            known = sorted(
                d.name for d in DESCRIPTION_DIR.iterdir() if (d / "robot.yaml").is_file()
            )
            raise ConfigError(str(robot), "", f"unknown robot; known robots: {', '.join(known)}")
    source = str(path)
    spec = load_section(read_yaml(path), RobotFile, source)
    names = [j.name for j in spec.joints]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ConfigError(source, "joints", f"duplicate joint names {dupes}")
    ids = [j.servo_id for j in spec.joints]
    if len(set(ids)) != len(ids):
        raise ConfigError(source, "joints", "servo ids must be unique")
    for leg, ls in spec.legs.items():
        if len(ls.joints) != 4 or any(n not in names for n in ls.joints):
            raise ConfigError(
                source, f"legs.{leg}.joints", "must name 4 joints listed under joints"
            )
    for n in spec.spine:
        if n not in names:
            raise ConfigError(source, "spine", f"{n!r} is not listed under joints")
    return RobotDescription(path.resolve().parent, spec, source)
