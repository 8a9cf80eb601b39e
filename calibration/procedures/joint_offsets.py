"""Joint zero offsets and directions: a reference pose on a stand, then one small move per joint.

The lab way (docs/calibration.md): the robot hangs on a stand with its feet free; with torque off
the operator puts every joint in the reference pose (the home keyframe, held by a jig) and the
procedure reads the servos: that gives ``offset = reading - direction * reference``. A servo's
own readings cannot tell its direction (a command of +d always reads back +d), so with torque on
each joint is moved by a small step and an external observer (the operator, a protractor, an
IMU; the true angle in simulation) says which way it really went.

:func:`estimate_joints` is the pure estimation; :func:`measure_joints` drives any driver, with the
jig and the observer passed in, so the same code runs on the robot and in simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from calibration.errors import CalibrationRefusedError
from hal.calibration import JointCalibration, JointsSection


@dataclass(frozen=True)
class JointGuards:
    """Limits a joint calibration must meet before it is written."""

    max_offset_rad: float = math.radians(20.0)
    max_spread_rad: float = math.radians(0.5)  # readings at the reference must hold still
    ratio_tolerance: float = 0.3  # observed / read step must be 1 within this
    min_follow: float = 0.5  # the reading must move at least this fraction of the command
    min_samples: int = 5


@dataclass(frozen=True)
class JointMeasurement:
    """Raw data of the procedure, in joint order (rad)."""

    names: tuple[str, ...]
    reference: np.ndarray  # true reference angles of the jig
    readings: np.ndarray  # (samples, joints) servo readings at the reference
    commanded_step: np.ndarray  # servo-space step commanded per joint
    reading_step: np.ndarray  # change of the reading during that step
    observed_step: np.ndarray  # change of the true angle seen by the observer


@dataclass(frozen=True)
class JointResult:
    """Estimated calibration per joint, with the worst reading spread at the reference."""

    joints: dict[str, JointCalibration]
    max_spread_rad: float


def estimate_joints(m: JointMeasurement, guards: JointGuards | None = None) -> JointResult:
    """Offsets and directions from a measurement; refuses implausible results (see guards)."""
    g = guards or JointGuards()
    readings = np.atleast_2d(np.asarray(m.readings, dtype=float))
    if readings.shape[0] < g.min_samples:
        raise CalibrationRefusedError(
            f"only {readings.shape[0]} readings at the reference pose; at least {g.min_samples} "
            "are needed"
        )
    n = len(m.names)
    for what, arr in (
        ("readings", readings[0]),
        ("reference", m.reference),
        ("commanded_step", m.commanded_step),
        ("reading_step", m.reading_step),
        ("observed_step", m.observed_step),
    ):
        if np.shape(arr) != (n,):
            raise ValueError(
                f"{what} must have one value per joint ({n}), got shape {np.shape(arr)}"
            )
    mean = readings.mean(axis=0)
    spread = readings.std(axis=0)
    out: dict[str, JointCalibration] = {}
    for i, name in enumerate(m.names):
        if spread[i] > g.max_spread_rad:
            raise CalibrationRefusedError(
                f"joint {name}: readings at the reference moved by {math.degrees(spread[i]):.2f} "
                f"deg RMS (allowed {math.degrees(g.max_spread_rad):.2f}); hold it in the jig"
            )
        cmd, read, seen = (
            float(m.commanded_step[i]),
            float(m.reading_step[i]),
            float(m.observed_step[i]),
        )
        if abs(read) < g.min_follow * abs(cmd) or cmd == 0.0:
            raise CalibrationRefusedError(
                f"joint {name}: commanded a {math.degrees(cmd):.1f} deg step but the reading moved "
                f"{math.degrees(read):.1f} deg; is the joint blocked, or its servo off?"
            )
        if seen == 0.0:
            raise CalibrationRefusedError(
                f"joint {name}: the observer saw no motion; watch the joint and repeat"
            )
        direction = 1 if seen * read > 0 else -1
        ratio = abs(seen) / abs(read)
        if math.isfinite(ratio) and abs(ratio - 1.0) > g.ratio_tolerance:
            raise CalibrationRefusedError(
                f"joint {name}: direction fit inconsistent: the observer saw "
                f"{math.degrees(seen):.1f} deg while the servo read {math.degrees(read):.1f} deg "
                f"(ratio {ratio:.2f}, allowed 1 +- {g.ratio_tolerance:g}); wrong joint watched, "
                "or a gear ratio in the servo config?"
            )
        offset = float(mean[i] - direction * m.reference[i])
        if abs(offset) > g.max_offset_rad:
            raise CalibrationRefusedError(
                f"joint {name}: zero offset {math.degrees(offset):.1f} deg exceeds "
                f"{math.degrees(g.max_offset_rad):.0f} deg; was the joint in the jig? Re-seat the "
                "horn, or check the servo id mapping"
            )
        out[name] = JointCalibration(offset_rad=offset, direction=direction)
    return JointResult(out, float(spread.max()) if n else 0.0)


def apply_calibration(
    names: Sequence[str], joints: dict[str, JointCalibration], readings: np.ndarray
) -> np.ndarray:
    """True joint angles from raw readings: (reading - offset) * direction."""
    cal = [joints.get(n, JointCalibration()) for n in names]
    off = np.array([c.offset_rad for c in cal])
    sign = np.array([c.direction for c in cal], dtype=float)
    return (np.asarray(readings, dtype=float) - off) * sign


# --- driving the robot -------------------------------------------------------------------------
def step_directions(
    reference_readings: np.ndarray, lower: np.ndarray, upper: np.ndarray, step_rad: float
) -> np.ndarray:
    """Per joint, a step of ``step_rad`` towards the middle of the range (servo space)."""
    mid = (np.asarray(lower) + np.asarray(upper)) / 2.0
    return np.where(reference_readings <= mid, step_rad, -step_rad)


def measure_joints(
    driver: object,
    place_reference: Callable[[], None],
    observe: Callable[[int], float],
    reference: np.ndarray,
    hold: Callable[[np.ndarray, float], None],
    step_rad: float = 0.15,
    samples: int = 10,
    settle_s: float = 0.3,
) -> JointMeasurement:
    """Run the procedure on an open driver (torque off): jig readings, then one step per joint.

    ``place_reference()`` returns once the robot is in the jig; ``observe(i)`` is the externally
    measured angle of joint ``i``; ``hold(targets, seconds)`` writes servo targets for that long.
    """
    place_reference()
    readings = np.array([driver.read_state().position for _ in range(samples)])  # type: ignore[attr-defined]
    ref_read = readings.mean(axis=0)
    clamp = driver.clamp  # type: ignore[attr-defined]
    steps = step_directions(ref_read, clamp.lower, clamp.upper, step_rad)
    driver.enable()  # type: ignore[attr-defined]
    n = len(ref_read)
    reading_step, observed_step = np.zeros(n), np.zeros(n)
    try:
        base = driver.read_state().position.copy()  # type: ignore[attr-defined]
        hold(base, settle_s)
        for i in range(n):
            before_read = driver.read_state().position[i]  # type: ignore[attr-defined]
            before_seen = observe(i)
            target = base.copy()
            target[i] += steps[i]
            hold(target, settle_s)
            reading_step[i] = driver.read_state().position[i] - before_read  # type: ignore[attr-defined]
            observed_step[i] = observe(i) - before_seen
            hold(base, settle_s)
    finally:
        driver.disable()  # type: ignore[attr-defined]
    return JointMeasurement(
        tuple(driver.joint_names),  # type: ignore[attr-defined]
        np.asarray(reference, dtype=float),
        readings,
        steps,
        reading_step,
        observed_step,
    )


def joints_section(result: JointResult, procedure: str, date: str) -> JointsSection:
    """The calibration-file section for ``result``."""
    return JointsSection(
        procedure=procedure,
        date=date,
        joints=dict(result.joints),
        max_residual_rad=min(result.max_spread_rad, 0.1),
    )
