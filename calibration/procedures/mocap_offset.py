"""Mocap rigid-body to trunk-frame offset: yaw from a straight walk, translation from a reference.

What a straight walk with equal strides makes observable, and what it does not:

- **yaw**: the trunk's x axis is, by definition, the walking direction of a straight walk, so the
  body's mean heading minus the direction of travel (per gait cycle, which cancels the spine's
  yaw sway and slow drift) is the body's yaw on the trunk.
- **translation**: not observable from the walk. A marker offset along x or y only shows through
  the trunk's yaw sway (about 2 degrees: 0.1 mm per 3 mm of offset), below foot slip. So the
  translation comes from a reference measurement while the robot stands: one loose marker held on
  a point of the trunk whose coordinates in the trunk frame are known from the MJCF (default: the
  top of the trunk box above the trunk origin). That fixes x, y and z.
- **roll/pitch** of the body on the trunk are assumed zero (markers mounted level); the reference
  reports the measured tilt so a badly mounted body is seen.

Pure estimation is :func:`estimate_mocap_offset`; :func:`record_walk` and
:func:`record_reference` drive any robot with any pose source. :class:`SimMocap` makes mocap
poses from the simulator's trunk pose with a known body offset and noise, for tests and ``--sim``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from calibration.errors import CalibrationRefusedError
from hal.calibration import MocapSection
from hal.rotations import (
    quat_from_yaw,
    quat_mul,
    quat_to_matrix,
    tilt_of,
    wrap_angle,
    yaw_from_quat,
)

#: a point on the trunk a loose marker can be held on: top of the trunk box over the origin (m)
DEFAULT_REFERENCE_POINT = (0.0, 0.0, 0.03)


@dataclass(frozen=True)
class MocapGuards:
    """Limits a mocap offset must meet before it is written."""

    min_distance_m: float = 0.3  # straight walk length after the transient
    min_cycles: int = 3
    max_heading_change_rad: float = math.radians(15.0)  # the walk must be straight
    max_yaw_spread_rad: float = math.radians(3.0)  # per-cycle yaw estimates must agree
    max_yaw_rad: float = math.radians(45.0)
    max_translation_m: float = 0.3
    max_reference_spread_m: float = 0.003  # the robot and the marker must hold still
    min_reference_samples: int = 10


@dataclass(frozen=True)
class MocapOffset:
    """Pose of the trunk in the rigid-body frame (``TrunkOffset`` convention) and diagnostics."""

    translation: np.ndarray  # trunk origin in the body frame (m)
    yaw_rad: float  # trunk yaw in the body frame (rad) = minus the body's yaw on the trunk
    quaternion: np.ndarray  # (w, x, y, z) of that yaw
    yaw_spread_rad: float
    walk_distance_m: float
    body_tilt_rad: float  # roll/pitch of the body while the robot stood (assumed level)
    reference_spread_m: float


def _yaw_per_cycle(
    t: np.ndarray, pos: np.ndarray, quat: np.ndarray, window_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per gait cycle: body heading minus direction of travel, and the direction of travel."""
    yaw = np.unwrap([yaw_from_quat(q) for q in quat])
    deltas, dirs = [], []
    start = 0
    while True:
        end = int(np.searchsorted(t, t[start] + window_s))
        if end >= len(t):
            break
        d = pos[end, :2] - pos[start, :2]
        direction = math.atan2(d[1], d[0])
        # The mean over the whole cycle cancels the spine's yaw sway.
        heading = float(np.mean(yaw[start : end + 1]))
        deltas.append(wrap_angle(heading - direction))
        dirs.append(direction)
        start = end
    return np.array(deltas), np.unwrap(np.array(dirs))


def estimate_mocap_offset(
    t: np.ndarray,
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    ref_body_pos: np.ndarray,
    ref_body_quat: np.ndarray,
    ref_marker_pos: np.ndarray,
    gait_period_s: float,
    reference_point: tuple[float, float, float] = DEFAULT_REFERENCE_POINT,
    transient_s: float = 3.0,
    guards: MocapGuards | None = None,
) -> MocapOffset:
    """Body-to-trunk offset from a straight walk (t, poses) and a standing reference measurement."""
    g = guards or MocapGuards()
    t = np.asarray(t, dtype=float)
    keep = t >= t[0] + transient_s
    t, pos, quat = t[keep], np.asarray(body_pos)[keep], np.asarray(body_quat)[keep]
    if len(t) < 2 or t[-1] - t[0] < g.min_cycles * gait_period_s:
        raise CalibrationRefusedError(
            f"straight walk too short: {max(t[-1] - t[0], 0.0) if len(t) else 0.0:.1f} s after the "
            f"{transient_s:g} s transient; walk at least {g.min_cycles} gait cycles "
            f"({transient_s + g.min_cycles * gait_period_s:.0f} s)"
        )
    distance = float(np.linalg.norm(pos[-1, :2] - pos[0, :2]))
    if distance < g.min_distance_m:
        raise CalibrationRefusedError(
            f"straight walk covered {distance:.2f} m; at least {g.min_distance_m:g} m is needed "
            "for the heading (walk longer, or check that the robot is walking)"
        )
    deltas, dirs = _yaw_per_cycle(t, pos, quat, gait_period_s)
    if len(deltas) < g.min_cycles:
        raise CalibrationRefusedError(
            f"only {len(deltas)} whole gait cycles in the walk; at least {g.min_cycles} are needed"
        )
    turned = float(abs(dirs[-1] - dirs[0]))
    if turned > g.max_heading_change_rad:
        raise CalibrationRefusedError(
            f"the walk was not straight: its direction changed by {math.degrees(turned):.1f} deg "
            f"(allowed {math.degrees(g.max_heading_change_rad):.0f}); calibrate the joints first, "
            "use equal strides and zero spine offset, and check the floor"
        )
    delta = float(np.mean(deltas))
    spread = float(np.std(deltas))
    if spread > g.max_yaw_spread_rad:
        raise CalibrationRefusedError(
            f"yaw estimates per gait cycle disagree by {math.degrees(spread):.2f} deg RMS "
            f"(allowed {math.degrees(g.max_yaw_spread_rad):.1f}); is the rigid body loose or "
            "badly tracked?"
        )
    if abs(delta) > g.max_yaw_rad:
        raise CalibrationRefusedError(
            f"the body is yawed {math.degrees(delta):.1f} deg on the trunk (allowed "
            f"{math.degrees(g.max_yaw_rad):.0f}); redefine the rigid body in the mocap software "
            "with its x axis roughly forward"
        )
    trunk_in_body = quat_from_yaw(-delta)
    translation, ref_spread, tilt = _reference_translation(
        ref_body_pos, ref_body_quat, ref_marker_pos, trunk_in_body, reference_point, g
    )
    return MocapOffset(translation, -delta, trunk_in_body, spread, distance, tilt, ref_spread)


def _reference_translation(
    body_pos: np.ndarray,
    body_quat: np.ndarray,
    marker_pos: np.ndarray,
    trunk_in_body: np.ndarray,
    reference_point: tuple[float, float, float],
    g: MocapGuards,
) -> tuple[np.ndarray, float, float]:
    body_pos, marker_pos = np.asarray(body_pos, float), np.asarray(marker_pos, float)
    n = len(body_pos)
    if n < g.min_reference_samples or len(marker_pos) != n or len(body_quat) != n:
        raise CalibrationRefusedError(
            f"reference measurement has {n} body and {len(marker_pos)} marker samples; "
            f"{g.min_reference_samples} matching samples of each are needed"
        )
    point = np.asarray(reference_point, dtype=float)
    us, tilts = [], []
    for p, q, m in zip(body_pos, body_quat, marker_pos, strict=True):
        r_body = quat_to_matrix(q)
        r_trunk = quat_to_matrix(quat_mul(q, trunk_in_body))
        origin = m - r_trunk @ point
        us.append(r_body.T @ (origin - p))
        tilts.append(tilt_of(q))
    us_arr = np.array(us)
    spread = float(np.max(np.linalg.norm(us_arr - us_arr.mean(axis=0), axis=1)))
    if spread > g.max_reference_spread_m:
        raise CalibrationRefusedError(
            f"reference measurement moved by {spread * 1000:.1f} mm (allowed "
            f"{g.max_reference_spread_m * 1000:.0f} mm); hold the marker on the reference point "
            "and keep the robot still"
        )
    u = us_arr.mean(axis=0)
    if float(np.linalg.norm(u)) > g.max_translation_m:
        raise CalibrationRefusedError(
            f"trunk origin is {np.linalg.norm(u):.3f} m from the rigid body (allowed "
            f"{g.max_translation_m:g} m); was the marker on the reference point of the trunk?"
        )
    return u, spread, float(np.mean(tilts))


# --- driving the robot -------------------------------------------------------------------------
BodyPoseFn = Callable[[], tuple[float, np.ndarray, np.ndarray]]


def record_walk(
    step: Callable[[], None],
    body_pose: BodyPoseFn,
    seconds: float,
    period: float,
    sample_every: int = 2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Call ``step`` (one control period of a straight walk) and record (t, pos, quat) of the body."""
    ts, ps, qs = [], [], []
    for k in range(round(seconds / period)):
        step()
        if k % sample_every == 0:
            t, p, q = body_pose()
            ts.append(t)
            ps.append(np.asarray(p, float))
            qs.append(np.asarray(q, float))
    return np.array(ts), np.array(ps), np.array(qs)


def record_reference(
    wait: Callable[[], None], body_pose: BodyPoseFn, marker: Callable[[], np.ndarray], samples: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``samples`` simultaneous body poses and reference-marker positions (``wait`` between)."""
    ps, qs, ms = [], [], []
    for _ in range(samples):
        wait()
        _, p, q = body_pose()
        ps.append(np.asarray(p, float))
        qs.append(np.asarray(q, float))
        ms.append(np.asarray(marker(), float))
    return np.array(ps), np.array(qs), np.array(ms)


class SimMocap:
    """Mocap of a rigid body mounted on the simulated trunk at a known offset, with noise."""

    def __init__(
        self,
        trunk_pose: Callable[[], object],
        body_translation: tuple[float, float, float] = (0.03, -0.02, 0.015),
        body_yaw_rad: float = math.radians(5.0),
        noise_m: float = 0.0005,
        noise_rad: float = math.radians(0.2),
        seed: int = 0,
    ) -> None:
        self._trunk_pose = trunk_pose
        self.body_translation = np.asarray(body_translation, dtype=float)
        self.body_yaw_rad = float(body_yaw_rad)
        self._body_q = quat_from_yaw(body_yaw_rad)
        self.noise_m, self.noise_rad = noise_m, noise_rad
        self._rng = np.random.default_rng(seed)

    def expected_offset(self) -> tuple[np.ndarray, float]:
        """The trunk-in-body translation and yaw a perfect calibration returns."""
        c, s = math.cos(self.body_yaw_rad), math.sin(self.body_yaw_rad)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return -(rz.T @ self.body_translation), -self.body_yaw_rad

    def body_pose(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(t, position, quaternion) of the rigid body as the mocap would report it."""
        pose = self._trunk_pose()
        q_t = np.asarray(pose.quaternion, float)  # type: ignore[attr-defined]
        p = np.asarray(pose.position, float) + quat_to_matrix(q_t) @ self.body_translation  # type: ignore[attr-defined]
        noise_q = quat_from_yaw(self._rng.normal(0.0, self.noise_rad))
        q = quat_mul(quat_mul(q_t, self._body_q), noise_q)
        return float(pose.t), p + self._rng.normal(0.0, self.noise_m, 3), q  # type: ignore[attr-defined]

    def marker(self, point: tuple[float, float, float] = DEFAULT_REFERENCE_POINT) -> np.ndarray:
        """A loose marker held on ``point`` of the trunk (trunk frame, m)."""
        pose = self._trunk_pose()
        q_t = np.asarray(pose.quaternion, float)  # type: ignore[attr-defined]
        p = np.asarray(pose.position, float) + quat_to_matrix(q_t) @ np.asarray(point, float)  # type: ignore[attr-defined]
        return p + self._rng.normal(0.0, self.noise_m, 3)


def mocap_section(offset: MocapOffset, procedure: str, date: str) -> MocapSection:
    """The calibration-file section for ``offset``."""
    return MocapSection(
        procedure=procedure,
        date=date,
        translation=[float(v) for v in offset.translation],
        yaw_rad=float(offset.yaw_rad),
        quaternion=[float(v) for v in offset.quaternion],
        yaw_spread_rad=float(offset.yaw_spread_rad),
        walk_distance_m=float(offset.walk_distance_m),
    )
