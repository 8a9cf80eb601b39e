"""Domain randomization of the training episodes (typed config, drawn at every reset).

Each entry is a ``[low, high]`` range sampled uniformly per episode; ``[v, v]`` fixes it. The
dynamics ranges go to the MuJoCo driver (``MujocoDriver.randomize``), the mocap ones to the mocap
mock of the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from simulation.mocap_stream import SimMocapConfig
from typedconfig import ConfigError


@dataclass(frozen=True)
class DomainRandomization:
    """Ranges ``[low, high]`` per episode: dynamics scales, latencies (s) and mocap noise (m)."""

    friction_scale: list[float] = field(
        default_factory=lambda: [1.0, 1.0], metadata={"lo": 0.05, "hi": 10.0}
    )
    mass_scale: list[float] = field(
        default_factory=lambda: [1.0, 1.0], metadata={"lo": 0.1, "hi": 10.0}
    )
    kp_scale: list[float] = field(
        default_factory=lambda: [1.0, 1.0], metadata={"lo": 0.05, "hi": 10.0}
    )
    command_latency_s: list[float] = field(
        default_factory=lambda: [0.0, 0.0], metadata={"lo": 0.0, "hi": 0.5}
    )
    mocap_noise_m: list[float] = field(
        default_factory=lambda: [0.0, 0.0], metadata={"lo": 0.0, "hi": 0.1}
    )
    mocap_latency_s: list[float] = field(
        default_factory=lambda: [0.0, 0.0], metadata={"lo": 0.0, "hi": 0.5}
    )
    # A zero-offset residual shared by the spine servos (rad): the robot walks with a constant
    # turn bias, the systematic error that integral compensation exists to remove.
    spine_offset_rad: list[float] = field(
        default_factory=lambda: [0.0, 0.0], metadata={"lo": -0.3, "hi": 0.3}
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if len(value) != 2 or not value[0] <= value[1]:
                raise ConfigError(
                    "randomization", f.name, f"must be [low, high] with low <= high, got {value!r}"
                )

    def as_dict(self) -> dict[str, list[float]]:
        """Plain dict (policy metadata, logs)."""
        return {f.name: [float(v) for v in getattr(self, f.name)] for f in fields(self)}


#: No randomization: the nominal robot and a perfect mocap.
NOMINAL = DomainRandomization()

#: The ranges the shipped policies were trained with (docs/training.md).
SHIPPED = DomainRandomization(
    friction_scale=[0.7, 1.3],
    mass_scale=[0.9, 1.1],
    kp_scale=[0.8, 1.2],
    command_latency_s=[0.0, 0.02],
    mocap_noise_m=[0.0, 0.002],
    mocap_latency_s=[0.0, 0.02],
    spine_offset_rad=[-0.05, 0.05],
)


def apply_dynamics(driver, rand: DomainRandomization, rng: np.random.Generator) -> None:
    """Draw this episode's dynamics from ``rng`` and hand them to the driver for its next reset."""

    def draw(r: list[float]) -> float:
        return float(r[0]) if r[0] == r[1] else float(rng.uniform(r[0], r[1]))

    lat = rand.command_latency_s
    driver.randomize(
        draw(rand.friction_scale),
        draw(rand.mass_scale),
        draw(rand.kp_scale),
        None if lat == [0.0, 0.0] else draw(lat),
    )
    if rand.spine_offset_rad != [0.0, 0.0]:
        bias = draw(rand.spine_offset_rad)
        driver.set_joint_offsets({j: bias for j in driver.robot.spec.spine})


def sample_mocap(
    base: SimMocapConfig, rand: DomainRandomization, rng: np.random.Generator
) -> SimMocapConfig:
    """The mocap config of one episode: noise and latency drawn from their ranges."""
    from dataclasses import replace

    lo, hi = rand.mocap_noise_m
    noise = base.noise_m if hi == 0.0 else float(rng.uniform(lo, hi))
    lo, hi = rand.mocap_latency_s
    latency = base.latency_s if hi == 0.0 else float(rng.uniform(lo, hi))
    return replace(base, noise_m=noise, latency_s=latency)
