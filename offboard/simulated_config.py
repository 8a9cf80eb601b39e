"""The offboard config tree of the simulated runs (eval, training, the demo): plus the mocap mock.

The simulated mocap's degradation (rate, noise, latency, dropouts) is a setting of the simulation
harness, not of the robot's planner, so it extends :class:`~offboard.config.OffboardConfig` here,
where the simulation package may be imported; the offboard service sees the base class only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from offboard.config import OffboardConfig, load_offboard_config
from simulation.mocap_stream import SimMocapConfig


@dataclass(frozen=True)
class SimulatedOffboardConfig(OffboardConfig):
    """The offboard config tree and ``sim_mocap``: how the simulated mocap degrades the pose."""

    sim_mocap: SimMocapConfig = field(default_factory=SimMocapConfig)


def load_simulated_config(path: str | Path | None = None) -> SimulatedOffboardConfig:
    """Load and validate the offboard config of a simulated run (default ``offboard/planner.yaml``)."""
    return load_offboard_config(path, SimulatedOffboardConfig)
