"""Typed config sections of the high level: path, sliding window, observation, reward, controllers.

Every section is a frozen dataclass loaded with :func:`typedconfig.load_section`, so an unknown key,
a wrong type or an out-of-range value is a ConfigError naming the file, the key and the range.
Defaults are sized for the slow robot: nominal stride 0.06 m, about 0.06 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from typedconfig import bounded, choice

# Effective track width of the feet (m) and nominal stride (m): the differential-drive model that
# turns a path curvature into a stride difference (see PurePursuitConfig.stride_per_curvature).
TRACK_WIDTH_M = 0.47
NOMINAL_STRIDE_M = 0.06


@dataclass(frozen=True)
class PathConfig:
    """Discretization spacing and the shape parameters of the named paths (m)."""

    spacing: float = bounded(0.1, 0.01, 1.0)
    straight_length: float = bounded(3.0, 0.1, 100.0)
    sine_amplitude: float = bounded(0.25, 0.0, 10.0)
    sine_wavelength: float = bounded(2.5, 0.1, 100.0)
    sine_length: float = bounded(5.0, 0.1, 100.0)
    circle_radius: float = bounded(1.0, 0.05, 100.0)
    figure8_radius: float = bounded(0.8, 0.05, 100.0)


@dataclass(frozen=True)
class WindowConfig:
    """Sliding window (eq. 2-3): n points; advance within ``advance_distance`` (m) of the first."""

    # With spacing 0.1 m the first point sits 0.08-0.18 m ahead and the last ~0.5 m ahead.
    n: int = bounded(5, 1, 64)
    advance_distance: float = bounded(0.08, 0.0, 5.0)


@dataclass(frozen=True)
class ObservationConfig:
    """Observation scaling and the integral compensation of SAC-IC (eq. 4-5, or version 3's).

    The sums are in metre-steps (one term per control step); each axis is clipped to its bound
    against windup. When the window advances more than ``ic_reset_advance`` points in one update,
    the sums are reset (``ic_reset_mode: reset``) or multiplied by ``ic_decay`` (``decay``).
    """

    integral: bool = False
    position_scale: float = bounded(2.0, 1e-6, 1e6)
    ic_scale: float = bounded(2.0, 1e-6, 1e6)
    ic_bound_x: float = bounded(0.5, 0.0, 1e6)
    ic_bound_y: float = bounded(0.5, 0.0, 1e6)
    ic_reset_advance: int = bounded(3, 0, 1000)
    ic_reset_mode: str = choice("reset", ("reset", "decay"))
    ic_decay: float = bounded(0.5, 0.0, 1.0)
    # Which integral term (docs/observation.md): 2 sums the first window point (eq. 5), 3 sums
    # the trunk's signed cross-track error to the path, zero in steady state on any path.
    version: int = bounded(2, 2, 3)
    ic_bound_e: float = bounded(0.5, 0.0, 1e6)  # version 3: bound of the sum (m·step)
    ic_band_m: float = bounded(0.1, 0.0, 1e6)  # version 3: sum only while |error| <= this (m)


@dataclass(frozen=True)
class RewardConfig:
    """Eq. 7 weights k_i: an explicit list (``weights``) or ``k1 * decay**(i-1)`` when it is empty.

    ``lateral_weight`` w multiplies the y terms, r = -sum k_i (x_i^2 + w y_i^2); w = 1 is the paper's
    eq. 7 (docs/training.md says why the shipped policies use more).
    """

    weights: list[float] = field(default_factory=list, metadata={"lo": 0.0, "hi": None})
    k1: float = bounded(1.0, 1e-9, 1e6)
    decay: float = bounded(0.7, 1e-6, 1.0)
    lateral_weight: float = bounded(1.0, 1e-6, 1e6)


@dataclass(frozen=True)
class PIConfig:
    """PI on cross-track error e (m, left +) and heading error h (rad): u = -(kp e + ki ∫e dt + kh h).

    u is the turn signal as a stride difference (m, right minus left: + turns left). The default
    gains place the kinematic closed loop at a spatial natural frequency of ~4 rad/m, damping ~0.8.
    """

    kp: float = bounded(0.45, 0.0, 100.0)
    ki: float = bounded(0.01, 0.0, 100.0)
    kh: float = bounded(0.18, 0.0, 100.0)
    integral_max: float = bounded(1.0, 0.0, 1e6)  # bound of ∫e dt (m s), anti-windup
    turn_max: float = bounded(0.04, 0.0, 0.4)  # bound of |u| (m)
    base_stride: float = bounded(NOMINAL_STRIDE_M, -0.2, 0.2)
    # phi = spine_gain * u (rad/m). Off by default: which way a spine offset turns the robot, and
    # how much, is robot-specific (wire/command.py: + turns this robot right) and is
    # to be measured in simulation; a gain < 0 then adds to the stride turn.
    spine_gain: float = bounded(0.0, -100.0, 100.0)


@dataclass(frozen=True)
class PurePursuitConfig:
    """Pure pursuit: look-ahead ``lookahead`` (m) along the path; κ = 2 y_L / L²; gains per curvature.

    Differential-drive approximation: strides l_l, l_r at step rate f give v = f (l_l + l_r)/2 and
    ω = f (l_r - l_l)/W, so κ = ω/v = Δl / (W l) with l the mean stride: Δl = κ W l. The default
    ``stride_per_curvature`` is W l = 0.47 * 0.06 m².
    """

    lookahead: float = bounded(0.3, 0.01, 10.0)
    stride_per_curvature: float = bounded(TRACK_WIDTH_M * NOMINAL_STRIDE_M, 0.0, 1.0)  # m per 1/m
    spine_per_curvature: float = bounded(0.0, -10.0, 10.0)  # rad per 1/m; off: see PIConfig
    curvature_max: float = bounded(4.0, 0.0, 100.0)  # 1/m
    base_stride: float = bounded(NOMINAL_STRIDE_M, -0.2, 0.2)
    # base stride / (1 + slowdown |κ|): shorter strides on sharp curves; 0 disables it.
    slowdown: float = bounded(0.0, 0.0, 100.0)


@dataclass(frozen=True)
class HighLevelConfig:
    """All high-level sections together, e.g. one ``highlevel:`` section of a YAML file."""

    path: PathConfig = field(default_factory=PathConfig)
    window: WindowConfig = field(default_factory=WindowConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    pi: PIConfig = field(default_factory=PIConfig)
    pure_pursuit: PurePursuitConfig = field(default_factory=PurePursuitConfig)
