"""The offboard planner's configuration file: one YAML with a section per component."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from offboard.highlevel_config import HighLevelConfig
from simulation.mocap_stream import SimMocapConfig
from typedconfig import bounded, load_section

DEFAULT_CONFIG = Path(__file__).resolve().parent / "planner.yaml"


@dataclass(frozen=True)
class LoopConfig:
    """High-level loop timing (the paper's low-frequency decisions) and episode limits."""

    control_period_s: float = bounded(0.1, 0.005, 2.0)
    seconds_max: float = bounded(600.0, 1.0, 36000.0)
    corridor_m: float = bounded(0.5, 0.05, 10.0)


@dataclass(frozen=True)
class PlannerConfig:
    """Everything the offboard side reads from its config file."""

    highlevel: HighLevelConfig = field(default_factory=HighLevelConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    sim_mocap: SimMocapConfig = field(default_factory=SimMocapConfig)
    extra: dict = field(default_factory=dict)  # sections other components validate themselves


KNOWN = ("highlevel", "loop", "sim_mocap")


def load_planner_config(path: str | Path | None = None) -> PlannerConfig:
    """Load and validate the planner config (the shipped default when ``path`` is None)."""
    from typedconfig import read_yaml

    p = Path(path) if path is not None else DEFAULT_CONFIG
    data = read_yaml(p)
    known = {k: v for k, v in data.items() if k in KNOWN}
    extra = {k: v for k, v in data.items() if k not in KNOWN}
    cfg = load_section(known, PlannerConfig, str(p))
    return PlannerConfig(cfg.highlevel, cfg.loop, cfg.sim_mocap, extra)
