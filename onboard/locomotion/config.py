"""Locomotion parameters, read from the ``locomotion`` section of robot.yaml."""

from __future__ import annotations

from dataclasses import dataclass, field

from hal.robot import RobotDescription
from typedconfig import bounded, load_section
from wire.command import CommandLimits


@dataclass(frozen=True)
class GaitConfig:
    """Walking gait: frequency shared with the spine, duty factor, swing lift, eq. 14 phases."""

    frequency_hz: float = bounded(0.8, 0.1, 3.0)
    # Above 0.75 so that three feet are on the ground at every support hand-over.
    duty_factor: float = bounded(0.8, 0.76, 0.95)
    lift_height_m: float = bounded(0.035, 0.0, 0.08)
    # eq. 14 relative phases: RF 0, LH 0.25, LF 0.5, RH 0.75
    phase_offsets: dict[str, float] = bounded(
        {"RF": 0.0, "LH": 0.25, "LF": 0.5, "RH": 0.75}, 0.0, 1.0
    )
    # Body shift away from the swinging foot (m), keeps the CoM inside the support triangle.
    body_shift_m: float = bounded(0.025, 0.0, 0.08)
    body_shift_lead: float = bounded(0.05, -0.25, 0.25)  # cycles
    # 0..1: how much of the arc-consistent sideways sweep turning strides get (0: skid-steer).
    turn_sweep: float = bounded(0.5, 0.0, 1.0)


@dataclass(frozen=True)
class SpineConfig:
    """Spine oscillator eq. 11-13: amplitudes a_i, phases phi_i, offset weights, phase lag."""

    amplitudes_rad: list[float] = bounded([0.1, 0.1, 0.1], 0.0, 0.5)
    phases_rad: list[float] = bounded([0.0, 3.141592653589793, 0.0], -6.3, 6.3)
    # How the command's offset phi is shared by the three joints (eq. 13's phi_0,i / phi).
    offset_weights: list[float] = bounded([1.0, 1.0, 1.0], -2.0, 2.0)
    # Phase of the spine wave relative to the gait clock (coordination with the legs), rad.
    phase_lag_rad: float = bounded(0.0, -6.3, 6.3)


@dataclass(frozen=True)
class IKConfig:
    """Damped least squares (eq. 8-10): damping only near a singularity, posture in null space."""

    damping: float = bounded(0.002, 0.0, 1.0)  # lambda_0 (m^2)
    singular_threshold: float = bounded(
        0.02, 0.0, 1.0
    )  # sigma_min of J (m/rad) below which damping is on
    iterations: int = bounded(1, 1, 50)
    tolerance_m: float = bounded(1e-4, 1e-7, 0.01)
    # Per iteration and per tick; just under the servos' 7.5 rad/s x 5 ms, so the IK never asks for
    # a jump the HAL would have to clamp (near a singularity it lags instead).
    max_step_rad: float = bounded(0.035, 0.001, 1.0)
    posture_gain: float = bounded(0.2, 0.0, 1.0)
    limit_margin_rad: float = bounded(0.02, 0.0, 0.2)


@dataclass(frozen=True)
class RampConfig:
    """How fast the applied command follows a new one (no jumps in joint targets)."""

    stride_rate_mps: float = bounded(0.1, 0.001, 5.0)  # m of stride per s
    spine_rate_radps: float = bounded(0.5, 0.001, 10.0)
    activity_rate: float = bounded(1.5, 0.01, 20.0)  # 1/s, gait start/stop blend


@dataclass(frozen=True)
class LocomotionConfig:
    """All locomotion parameters; defaults here, overrides in robot.yaml ``locomotion``."""

    gait: GaitConfig = field(default_factory=GaitConfig)
    spine: SpineConfig = field(default_factory=SpineConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    ramp: RampConfig = field(default_factory=RampConfig)
    limits: CommandLimits = field(default_factory=CommandLimits)
    default_stride_m: float = bounded(0.06, -0.2, 0.2)

    def __post_init__(self) -> None:
        if set(self.gait.phase_offsets) != {"RF", "LH", "LF", "RH"}:
            raise ValueError("gait.phase_offsets must give RF, LH, LF and RH")
        if len(self.spine.amplitudes_rad) != 3 or len(self.spine.phases_rad) != 3:
            raise ValueError("spine amplitudes and phases need one value per spine joint (3)")


def load_locomotion_config(robot: RobotDescription) -> LocomotionConfig:
    """The robot's locomotion config (validated; errors name robot.yaml and the key)."""
    return load_section(robot.spec.locomotion, LocomotionConfig, robot.source, "locomotion")
