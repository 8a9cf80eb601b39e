"""The offboard's configuration: one YAML file (``offboard/planner.yaml``), one typed tree.

:class:`OffboardConfig` is the root; every section below it is a frozen dataclass loaded with
:mod:`typedconfig`, so an unknown key, a wrong type or an out-of-range value is a ConfigError naming
the file, the dotted key and the allowed range. Sections whose keys depend on a registry validate
themselves against the config class the registry declares: ``controllers`` (each controller's
config sits next to the controller, e.g. ``PIConfig`` in ``offboard/controllers/pi.py``) and
``offboard.mocap`` (the source's config class). The simulated runs (eval, training, demo) add the
simulated mocap's section in :mod:`offboard.simulated_config`. Reference:
``docs/configuration.md``. Defaults are sized for the slow robot: nominal stride 0.06 m, about
0.06 m/s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from hal.calibration import CalibrationFile, TurningModel, default_path, read_calibration
from offboard.arming import StopRecovery
from offboard.controllers import CONTROLLERS, ControllerConfigs, controller_names
from offboard.controllers.pure_pursuit import PurePursuitConfig
from offboard.fusion import FusionConfig
from offboard.mocap.base import MocapConfig, TrunkOffset, source_class
from offboard.observation import ObservationConfig
from offboard.path_manager import WindowConfig
from offboard.paths import PathConfig
from offboard.reward import RewardConfig
from offboard.supervisor import SupervisorConfig
from typedconfig import ConfigError, bounded, load_section, read_yaml
from wire.link import DEFAULT_ENDPOINT, LinkConfig
from wire.protocol.clock_offset import ClockSyncConfig
from wire.protocol.validator import ValidatorConfig

DEFAULT_CONFIG = Path(__file__).resolve().parent / "planner.yaml"

T = TypeVar("T", bound="OffboardConfig")


@dataclass(frozen=True)
class HighLevelConfig:
    """What the high level sees of the path: discretization, window, observation and reward."""

    path: PathConfig = field(default_factory=PathConfig)
    window: WindowConfig = field(default_factory=WindowConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)


@dataclass(frozen=True)
class LoopConfig:
    """High-level loop timing (the paper's low-frequency decisions) and the episode limit."""

    control_period_s: float = bounded(0.1, 0.005, 2.0)
    seconds_max: float = bounded(600.0, 1.0, 36000.0)


@dataclass(frozen=True)
class OffboardLinkConfig(LinkConfig):
    """The offboard's zenoh session: connects to the onboard on loopback port 7447 by default."""

    connect: list[str] = field(default_factory=lambda: [DEFAULT_ENDPOINT])


@dataclass(frozen=True)
class OffboardSection:
    """The step's fusion and supervisor, and the service: command repeats, stop hold, link, mocap.

    ``supervisor.corridor_m`` is the one corridor half-width (eval, training and the service).
    ``commands_per_period``: commands (and offboard heartbeats) sent per control period; the
    controller decides once per period and the decision is resent in between, so the onboard
    watchdog sees several commands per ``cmd_timeout``. ``stop_hold_s``: STOP commands sent after
    a latched stop (path complete, corridor) before the service exits. ``start_timeout_s``: how
    long to wait for the onboard heartbeat and the first pose (and, with ``--arm``, for the
    onboard to confirm the arm). ``recovery``: per supervisor cause, ``auto`` or ``arm``.
    ``mocap``: ``{source: NAME, NAME: {...}}``, ``sim`` (the simulator's zenoh stream) or any
    registered source.
    """

    commands_per_period: int = bounded(2, 1, 20)
    stop_hold_s: float = bounded(0.5, 0.0, 10.0)
    start_timeout_s: float = bounded(20.0, 0.1, 600.0)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    recovery: StopRecovery = field(default_factory=StopRecovery)
    state_validator: ValidatorConfig = field(default_factory=ValidatorConfig)
    heartbeat_validator: ValidatorConfig = field(default_factory=ValidatorConfig)
    clock: ClockSyncConfig = field(default_factory=ClockSyncConfig)
    link: OffboardLinkConfig = field(default_factory=OffboardLinkConfig)
    mocap: MocapConfig = field(default_factory=MocapConfig)


@dataclass(frozen=True)
class OffboardConfig:
    """Everything the offboard reads from its config file.

    ``calibration``: the robot's calibration file, whose ``mocap`` section is the trunk offset of
    a rigid-body mocap source (None: ``calibration/robots/<robot_id>.yaml`` when it exists).
    """

    highlevel: HighLevelConfig = field(default_factory=HighLevelConfig)
    controllers: ControllerConfigs = field(default_factory=ControllerConfigs)
    loop: LoopConfig = field(default_factory=LoopConfig)
    offboard: OffboardSection = field(default_factory=OffboardSection)
    calibration: str | None = None


#: Keys of earlier layouts of this file and where they live now.
MOVED = {
    ("highlevel", "pi"): "controllers.pi",
    ("highlevel", "pure_pursuit"): "controllers.pure-pursuit",
    ("loop", "corridor_m"): "offboard.supervisor.corridor_m",
}


#: Sections that only the simulated runs read (offboard/simulated_config.py).
SIMULATION_SECTIONS = ("sim_mocap",)


def _check_moved(data: dict[str, Any], source: str) -> None:
    for (section, key), new in MOVED.items():
        value = data.get(section)
        if isinstance(value, dict) and key in value:
            raise ConfigError(
                source,
                f"{section}.{key}",
                f"this key has moved: write it as {new} (docs/configuration.md)",
            )


def load_offboard_config(
    path: str | Path | None = None,
    cls: type[T] = OffboardConfig,  # type: ignore[assignment]
    robot_id: str | None = "salamander",
) -> T:
    """Load and validate the config tree ``cls`` (the shipped default file when ``path`` is None);
    with ``robot_id``, the robot's turning calibration fills the settings it calibrates
    (:func:`with_turning_calibration`)."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    data = read_yaml(p)
    _check_moved(data, str(p))
    fields = {f.name for f in dataclasses.fields(cls)}
    for key in SIMULATION_SECTIONS:
        if key in data and key not in fields:
            raise ConfigError(
                str(p),
                key,
                "a section of the simulated runs: load this file with "
                "offboard.simulated_config.load_simulated_config",
            )
    cfg = load_section(data, cls, str(p))
    return with_turning_calibration(cfg, robot_id) if robot_id is not None else cfg


def stride_per_curvature(model: TurningModel, source: str) -> float:
    """The stride difference (right - left, m) that turns at 1/m, from a fitted turning model."""
    c1 = model.per_stride_difference
    if not c1 <= -1.0:
        raise ConfigError(
            source,
            "turning.model.per_stride_difference",
            f"is {c1}: a longer left stride must turn right (negative, at most -1 /m per m); "
            "re-run `salamander calibrate turning`",
        )
    return -1.0 / c1


def with_turning_calibration(cfg: T, robot_id: str) -> T:
    """``cfg`` with the unset ``stride_per_curvature`` of every pure-pursuit controller taken from
    the robot's turning calibration (``cfg.calibration``, else calibration/robots/<robot_id>.yaml).

    A value the file gives is kept. Without a turning section the controllers fall back on the
    differential-drive model (offboard/controllers/pure_pursuit.py).
    """
    return _with_turning(cfg, read_calibration(robot_id, path=cfg.calibration), robot_id)


def _with_turning(cfg: T, cal: CalibrationFile | None, robot_id: str) -> T:
    if cal is None or cal.turning is None:
        return cfg
    gain = stride_per_curvature(cal.turning.model, cfg.calibration or str(default_path(robot_id)))
    sections = dict(cfg.controllers.sections)
    for name in controller_names():
        config_cls = CONTROLLERS.config_class(name)
        if config_cls is None or not issubclass(config_cls, PurePursuitConfig):
            continue
        section = cfg.controllers.section(name)
        if section.stride_per_curvature is None:
            sections[name] = dataclasses.replace(section, stride_per_curvature=gain)
    return dataclasses.replace(cfg, controllers=ControllerConfigs(sections))


def with_calibration(cfg: T, robot_id: str, source: str = "offboard config") -> T:
    """``cfg`` with its mocap source's trunk offset and its turning settings
    (:func:`with_turning_calibration`) read from the robot's calibration file.

    Applies to rigid-body sources (the simulator's stream is the trunk frame itself) when the
    calibration file has a ``mocap`` section; a file named by ``cfg.calibration`` is validated
    whatever the source. An offset given in the mocap settings as well is
    refused: the calibration file is its one source.
    """
    cal = read_calibration(robot_id, path=cfg.calibration)  # a given file is always validated
    cfg = _with_turning(cfg, cal, robot_id)
    mocap = cfg.offboard.mocap
    rigid_body = getattr(source_class(mocap.source, source), "rigid_body", True)
    if not rigid_body or cal is None or cal.mocap is None:
        return cfg
    settings = mocap.resolved()
    where = cfg.calibration or str(default_path(robot_id))
    if getattr(settings, "trunk_offset", None) is not None:
        raise ConfigError(
            source,
            f"offboard.mocap.{mocap.source}.trunk_offset",
            f"the trunk offset is calibrated in {where} (its mocap section); remove it here",
        )
    offset = TrunkOffset(list(cal.mocap.translation), list(cal.mocap.quaternion))
    settings = dataclasses.replace(settings, trunk_offset=offset)
    off = dataclasses.replace(cfg.offboard, mocap=dataclasses.replace(mocap, settings=settings))
    return dataclasses.replace(cfg, offboard=off)
