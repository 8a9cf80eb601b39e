"""The offboard config tree of the simulated runs (eval, training, the demo): plus the mocap mock
and how a simulated run starts.

The simulated mocap's degradation (rate, noise, latency, dropouts) and the start of a lockstep run
are settings of the simulation harness, not of the robot's planner, so they extend
:class:`~offboard.config.OffboardConfig` here, where the simulation package may be imported; the
offboard service sees the base class only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from offboard.config import OffboardConfig, load_offboard_config
from simulation.mocap_stream import SimMocapConfig
from typedconfig import bounded


@dataclass(frozen=True)
class SimStartConfig:
    """How a lockstep run (eval, results, training's evaluations) starts."""

    # The robot stands on the floor this long, its mocap streaming, before the first high-level
    # step: on the robot it has stood through its soft start while the planner started and armed
    # it, and a gait started on a robot still settling from the home keyframe begins differently.
    stand_s: float = bounded(2.0, 0.0, 60.0)


@dataclass(frozen=True)
class SimulatedOffboardConfig(OffboardConfig):
    """The offboard config tree, ``sim_mocap`` (how the simulated mocap degrades the pose) and
    ``sim_start`` (how a lockstep run starts)."""

    sim_mocap: SimMocapConfig = field(default_factory=SimMocapConfig)
    sim_start: SimStartConfig = field(default_factory=SimStartConfig)


def load_simulated_config(
    path: str | Path | None = None, robot_id: str | None = "salamander"
) -> SimulatedOffboardConfig:
    """Load and validate the offboard config of a simulated run (default ``offboard/planner.yaml``)
    for the robot ``robot_id`` (its turning calibration; None: none applied)."""
    return load_offboard_config(path, SimulatedOffboardConfig, robot_id)
