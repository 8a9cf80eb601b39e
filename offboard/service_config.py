"""The offboard service's config: the planner file plus its optional ``offboard:`` section.

``offboard/planner.yaml`` (or ``--config FILE``) is read by :func:`load_planner_config`; the
``offboard:`` section lands in ``PlannerConfig.extra`` and is validated here, so an unknown key,
a wrong type or an out-of-range value is a ConfigError naming the file, the key and the range.
Every key has a default: a planner file without the section runs the offboard as documented in
``docs/demo.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from offboard.arming import StopRecovery
from offboard.fusion import FusionConfig
from offboard.planner_config import DEFAULT_CONFIG, PlannerConfig, load_planner_config
from offboard.supervisor import SupervisorConfig
from typedconfig import ConfigError, bounded, load_section
from wire.link import DEFAULT_ENDPOINT, LinkConfig
from wire.protocol.clock_offset import ClockSyncConfig
from wire.protocol.validator import ValidatorConfig

SECTION = "offboard"


@dataclass(frozen=True)
class OffboardLinkConfig(LinkConfig):
    """The offboard's zenoh session: connects to the onboard on loopback port 7447 by default."""

    connect: list[str] = field(default_factory=lambda: [DEFAULT_ENDPOINT])


@dataclass(frozen=True)
class OffboardSection:
    """Service settings: command repeats, stop hold, start-up wait, fusion, supervisor, link, mocap.

    ``commands_per_period``: commands (and offboard heartbeats) sent per control period; the
    controller decides once per period and the decision is resent in between, so the onboard
    watchdog sees several commands per ``cmd_timeout``. ``stop_hold_s``: STOP commands sent after
    a latched stop (path complete, corridor) before the service exits. ``start_timeout_s``: how
    long to wait for the onboard heartbeat and the first pose (and, with ``--arm``, for the
    onboard to confirm the arm). ``recovery``: per supervisor cause, ``auto`` or ``arm``.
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
    # {"source": NAME, NAME: {...}}: "sim" (zenoh stream from the simulator) or any registered source.
    mocap: dict[str, Any] = field(default_factory=lambda: {"source": "sim"})


@dataclass(frozen=True)
class ServiceConfig:
    """What ``salamander offboard`` runs with: the planner config and the offboard section."""

    planner: PlannerConfig
    offboard: OffboardSection
    source: str = str(DEFAULT_CONFIG)


def load_offboard_section(planner: PlannerConfig, source: str) -> OffboardSection:
    """Validate ``planner.extra['offboard']``; the supervisor corridor defaults to loop.corridor_m."""
    raw = planner.extra.get(SECTION) or {}
    section = load_section(raw, OffboardSection, source, SECTION)
    sup_raw = raw.get("supervisor") or {}
    if "corridor_m" not in sup_raw:
        sup = dataclasses.replace(section.supervisor, corridor_m=planner.loop.corridor_m)
        section = dataclasses.replace(section, supervisor=sup)
    mocap = dict(section.mocap)
    if "source" not in mocap:
        raise ConfigError(source, f"{SECTION}.mocap.source", "required key is missing (e.g. sim)")
    name = mocap["source"]
    extra = set(mocap) - {"source", name}
    if extra:
        raise ConfigError(
            source, f"{SECTION}.mocap.{sorted(extra)[0]}", f"unknown key; allowed: source, {name}"
        )
    if name == "sim":
        from offboard.mocap.zenoh_stream import SimSourceConfig

        load_section(mocap.get("sim") or {}, SimSourceConfig, source, f"{SECTION}.mocap.sim")
    return section


def load_service_config(path: str | Path | None = None) -> ServiceConfig:
    """Load the planner config (default ``offboard/planner.yaml``) and its offboard section."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    planner = load_planner_config(p)
    return ServiceConfig(planner, load_offboard_section(planner, str(p)), str(p))
