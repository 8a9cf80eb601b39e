"""The onboard service's configuration file (``onboard/onboard.yaml`` is the shipped default).

One YAML mapping with a section per component; every section is a typed dataclass loaded with
:mod:`typedconfig`, so an unknown key, a wrong type or an out-of-range value is a ConfigError that
names the file, the dotted key and the allowed range. Reference: ``docs/onboard.md``.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from onboard.modes import ModeConfig
from onboard.stand_ramp import StandRampConfig
from typedconfig import ConfigError, bounded, choice, load_section, read_yaml
from wire.link import DEFAULT_ENDPOINT, LinkConfig
from wire.protocol.clock_offset import ClockSyncConfig
from wire.protocol.keys import validate_name
from wire.protocol.validator import ValidatorConfig

if TYPE_CHECKING:
    from hal.robot import RobotDescription

DEFAULT_CONFIG = Path(__file__).resolve().parent / "onboard.yaml"
DRIVER_NAMES = ("mujoco", "can", "dynamixel")


@dataclass(frozen=True)
class LoopConfig:
    """Loop rates (Hz), the offboard-heartbeat timeout (s) and the timing-statistics window."""

    rate_hz: float = bounded(200.0, 10.0, 1000.0)
    state_rate_hz: float = bounded(50.0, 1.0, 1000.0)
    heartbeat_rate_hz: float = bounded(20.0, 1.0, 1000.0)
    # The offboard heartbeat older than this -> link lost -> SAFE_STOP (only once one was heard).
    link_timeout_s: float = bounded(0.5, 0.02, 60.0)
    stats_window: int = bounded(1000, 10, 1_000_000)  # loop periods kept for p50/p99/max


@dataclass(frozen=True)
class OnboardLinkConfig(LinkConfig):
    """The onboard's zenoh session: listens on loopback port 7447 unless configured."""

    listen: list[str] = field(default_factory=lambda: [DEFAULT_ENDPOINT])


@dataclass(frozen=True)
class TelemetryConfig:
    """Where the MCAP log goes (a new file per run in ``log_dir``; none when null), the size of
    the recorder's queue (records; a full queue drops and counts) and its flush period (s)."""

    log_dir: str | None = None
    queue_size: int = bounded(4096, 16, 1_000_000)
    flush_s: float = bounded(0.2, 0.01, 10.0)


@dataclass(frozen=True)
class DriverConfig:
    """HAL driver by registry name, and keyword arguments for its constructor."""

    name: str = choice("mujoco", DRIVER_NAMES)
    kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class OnboardConfig:
    """Everything ``salamander onboard`` reads from its config file."""

    robot: str = "salamander"  # robot description name or path to robot.yaml
    robot_id: str | None = None  # None: robot.yaml's robot_id
    # Joint calibration of the bus drivers; None: calibration/robots/<robot.yaml robot_id>.yaml
    # when it exists.
    calibration: str | None = None
    loop: LoopConfig = field(default_factory=LoopConfig)
    modes: ModeConfig = field(default_factory=ModeConfig)
    stand: StandRampConfig = field(default_factory=StandRampConfig)
    validator: ValidatorConfig = field(default_factory=ValidatorConfig)
    clock: ClockSyncConfig = field(default_factory=ClockSyncConfig)
    link: OnboardLinkConfig = field(default_factory=OnboardLinkConfig)
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    driver: DriverConfig = field(default_factory=DriverConfig)

    @property
    def period(self) -> float:
        """Control period (s)."""
        return 1.0 / self.loop.rate_hz


def check_config(cfg: OnboardConfig, source: str) -> OnboardConfig:
    """Cross-field checks the per-field ranges cannot express; raises ConfigError."""
    if cfg.robot_id is not None:
        try:
            validate_name(cfg.robot_id)
        except ValueError as exc:
            raise ConfigError(source, "robot_id", str(exc)) from None
    for key in ("state_rate_hz", "heartbeat_rate_hz"):
        value = getattr(cfg.loop, key)
        if value > cfg.loop.rate_hz:
            raise ConfigError(
                source,
                f"loop.{key}",
                f"{value!r} is above loop.rate_hz ({cfg.loop.rate_hz!r}); allowed [1, rate_hz]",
            )
    if cfg.modes.cmd_timeout < 2.0 / cfg.loop.rate_hz:
        raise ConfigError(
            source,
            "modes.cmd_timeout",
            f"{cfg.modes.cmd_timeout!r} s is shorter than two loop periods "
            f"({2.0 / cfg.loop.rate_hz:g} s); allowed [2 / rate_hz, 5]",
        )
    check_driver_kwargs(cfg.driver, source)
    return cfg


def driver_kwargs(cfg: OnboardConfig, robot: RobotDescription) -> dict[str, Any]:
    """The driver's constructor arguments: the config's, and a bus driver's joint calibration.

    The joints section of the robot's calibration file (``calibration``, by default
    ``calibration/robots/<robot_id>.yaml`` when it exists) becomes the bus driver's offsets and
    directions. The simulated robot has no servo offsets to correct: the mujoco driver gets none
    (a file given explicitly is still validated). Raises ConfigError naming the file and the key.
    """
    from hal.calibration import joint_mapping, read_calibration

    kwargs = dict(cfg.driver.kwargs)
    simulated = cfg.driver.name == "mujoco"
    if simulated and cfg.calibration is None:
        return kwargs
    mapping = joint_mapping(read_calibration(robot.robot_id, robot.joint_names, cfg.calibration))
    if mapping and not simulated:
        kwargs["calibration"] = mapping
    return kwargs


def check_driver_kwargs(driver: DriverConfig, source: str) -> None:
    """Refuse keyword arguments the driver's constructor does not name (it would ignore them)."""
    from hal.registry import driver_class

    cls = driver_class(driver.name)
    params = {
        name
        for klass in cls.__mro__
        if "__init__" in vars(klass)
        for name, p in inspect.signature(klass.__init__).parameters.items()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }
    # The service passes these itself; the calibration comes from the calibration file.
    allowed = sorted(params - {"self", "robot", "period", "calibration"})
    for key in driver.kwargs:
        if key == "calibration":
            raise ConfigError(
                source,
                "driver.kwargs.calibration",
                "the joint calibration is read from the robot's calibration file: give its path "
                "as the top-level calibration key (docs/calibration.md)",
            )
        if key not in allowed:
            raise ConfigError(
                source,
                f"driver.kwargs.{key}",
                f"unknown argument of the {driver.name} driver; allowed: {', '.join(allowed)}",
            )


def load_onboard_config(
    path: str | Path | None = None, attached: Collection[str] = ()
) -> OnboardConfig:
    """Load and check the onboard config (the shipped default when ``path`` is None).

    ``attached`` names top-level sections of the file that belong to components run beside the
    service (their own loaders read them); any other key the config does not know is an error.
    """
    p = Path(path) if path is not None else DEFAULT_CONFIG
    data = {k: v for k, v in read_yaml(p).items() if k not in attached}
    return check_config(load_section(data, OnboardConfig, str(p)), str(p))


def with_changes(cfg: OnboardConfig, **sections: Any) -> OnboardConfig:
    """``cfg`` with whole sections or top-level values replaced (None leaves one as it is)."""
    return dataclasses.replace(cfg, **{k: v for k, v in sections.items() if v is not None})
