"""Random target paths for training and a fixed validation set (pure, seeded, no I/O but the CSVs).

Every path is a curvature profile κ(s) over its arc length, integrated from the origin heading +x,
so the curvature bound is exact by construction: |κ| never exceeds ``1 / min_radius_m``.

| family | κ(s) |
|---|---|
| straight | 0 |
| arc | one constant κ, left or right |
| s-curve | +κ for one arc, then -κ for the same angle, then straight |
| corner | straight leg, an arc of radius r turning 30-120° (the rounded corner), straight leg |
| spiral | κ linear in s between two values of the same sign (a clothoid piece) |
| spline | a uniform cubic B-spline of random control values in [-κ_max, κ_max] |

The bound of 1/0.4 m is tighter than the learned action range can turn the robot: walking open
loop with strides (0, 0.08) m the trunk circles at a radius of 0.51 m (0.46 m with the spine at
-0.1 rad, the range's end), so the tightest corners cannot be followed exactly and test how a
controller cuts them.

A training episode draws a family by weight, its parameters, and a direction (:func:`sample_path`);
the optional curriculum lets κ_max grow with the episode count (:func:`curvature_limit`). The
validation set (:func:`validation_set`) comes from its own seed sequence, which no training env
seed produces, and is committed as CSV files (``offboard/validation/``, :func:`write_validation_set`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from offboard.paths import Path2D, resample
from typedconfig import ConfigError, bounded

FAMILIES = ("straight", "arc", "s-curve", "corner", "spiral", "spline")

#: Arc-length step (m) of the curvature integration before resampling to the path spacing.
INTEGRATION_STEP_M = 0.005
#: Entropy of the validation set's seed sequence; training seeds are small integers per env rank.
VALIDATION_ENTROPY = 0x5A1A_3A7D_E6A1_0001
#: Families of the validation set, each ``VALIDATION_PER_FAMILY`` times; straight lines are the
#: ``straight`` scenario already.
VALIDATION_FAMILIES = ("arc", "s-curve", "corner", "spiral", "spline")
VALIDATION_PER_FAMILY = 2
#: Lateral start offsets (m, left +) of the validation paths in turn, heading along the path: on
#: the path, as the reported curves start, so a validation figure is tracking, not recovery
#: (training covers the Fig. 5 offsets through its own start distribution).
VALIDATION_STARTS_M = (0.0,)
#: Spacing (m) of the waypoints written to the validation CSVs (finer than the planner's 0.1 m).
VALIDATION_WAYPOINT_SPACING_M = 0.02
#: Corner angles (rad) drawn for the ``corner`` family.
CORNER_ANGLE_RAD = (math.radians(30.0), math.radians(120.0))
#: Control values of the ``spline`` curvature profile: one per this many metres, at least 4.
SPLINE_KNOT_SPACING_M = 0.6


@dataclass(frozen=True)
class PathGeneratorConfig:
    """The distribution of generated training paths and its curriculum.

    ``min_radius_m`` bounds the curvature of every family (1/0.4 m: the tight corners the
    robot must follow). With ``curriculum_episodes`` > 0 the bound starts at
    ``1 / curriculum_start_radius_m`` and grows linearly to ``1 / min_radius_m`` over that many
    episodes of an env.
    """

    families: list[str] = field(default_factory=lambda: list(FAMILIES))
    weights: list[float] = field(
        default_factory=lambda: [1.0] * len(FAMILIES), metadata={"lo": 0.0, "hi": 1e6}
    )
    length_m: list[float] = field(
        default_factory=lambda: [2.0, 4.0], metadata={"lo": 0.2, "hi": 100.0}
    )
    min_radius_m: float = bounded(0.4, 0.05, 100.0)
    max_radius_m: float = bounded(3.0, 0.05, 1000.0)
    curriculum_episodes: int = bounded(0, 0, 10_000_000)
    curriculum_start_radius_m: float = bounded(2.0, 0.05, 1000.0)

    def __post_init__(self) -> None:
        unknown = [f for f in self.families if f not in FAMILIES]
        if unknown:
            raise ConfigError(
                "path generator", "families", f"unknown {unknown}; use some of {list(FAMILIES)}"
            )
        if not self.families:
            raise ConfigError("path generator", "families", "must name at least one family")
        if len(self.weights) != len(self.families):
            raise ConfigError(
                "path generator",
                "weights",
                f"{len(self.weights)} weights for {len(self.families)} families; give one each",
            )
        if sum(self.weights) <= 0.0:
            raise ConfigError("path generator", "weights", "at least one weight must be > 0")
        lo, hi = self.length_m if len(self.length_m) == 2 else (1.0, 0.0)
        if not lo <= hi:
            raise ConfigError(
                "path generator", "length_m", f"must be [low, high], low <= high: {self.length_m}"
            )
        if self.max_radius_m < self.min_radius_m:
            raise ConfigError(
                "path generator",
                "max_radius_m",
                f"{self.max_radius_m} is below min_radius_m {self.min_radius_m}",
            )


@dataclass(frozen=True)
class GeneratedPath:
    """Points (N, 2) of one generated path, starting at the origin heading +x unless turned."""

    family: str
    points: np.ndarray
    max_curvature: float  # 1/m, the largest |κ| of the profile


@dataclass(frozen=True)
class ValidationPath:
    """One path of the fixed validation set and its start (lateral offset, heading error)."""

    name: str
    family: str
    index: int
    path: GeneratedPath
    start_offset_m: float
    start_yaw_rad: float


def curvature_limit(cfg: PathGeneratorConfig, episode: int) -> float:
    """The curvature bound (1/m) at ``episode`` (0-based) of an env under the curriculum."""
    final = 1.0 / cfg.min_radius_m
    if cfg.curriculum_episodes <= 0:
        return final
    start = min(1.0 / cfg.curriculum_start_radius_m, final)
    frac = min(max(episode / cfg.curriculum_episodes, 0.0), 1.0)
    return start + frac * (final - start)


def integrate_curvature(kappa: np.ndarray, step: float) -> np.ndarray:
    """Points (N + 1, 2) of the curve with curvature ``kappa`` (N,) per arc-length ``step`` (m).

    The heading is integrated by the midpoint rule per step, so a constant κ gives points on the
    circle exactly (each chord turns by κ step).
    """
    k = np.asarray(kappa, dtype=float)
    turn = k * step
    heading_after = np.cumsum(turn)
    mid = heading_after - 0.5 * turn
    # Chord of an arc of angle a and length step: step * sinc(a / 2).
    chord = step * np.sinc(turn / (2.0 * math.pi))
    xy = np.column_stack((chord * np.cos(mid), chord * np.sin(mid)))
    return np.vstack(((0.0, 0.0), np.cumsum(xy, axis=0)))


def _radius(rng: np.random.Generator, cfg: PathGeneratorConfig, kappa_max: float) -> float:
    lo = max(cfg.min_radius_m, 1.0 / kappa_max)
    hi = max(cfg.max_radius_m, lo)
    # Log-uniform: tight and wide radii equally often per octave.
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _sign(rng: np.random.Generator) -> float:
    return 1.0 if rng.random() < 0.5 else -1.0


def _bspline(control: np.ndarray, n: int) -> np.ndarray:
    """A uniform cubic B-spline of ``control`` (M >= 4,) sampled at n points along it."""
    segs = len(control) - 3
    u = np.linspace(0.0, segs, n, endpoint=False)
    i = np.minimum(u.astype(int), segs - 1)
    t = u - i
    b0 = (1 - t) ** 3 / 6.0
    b1 = (3 * t**3 - 6 * t**2 + 4) / 6.0
    b2 = (-3 * t**3 + 3 * t**2 + 3 * t + 1) / 6.0
    b3 = t**3 / 6.0
    c = control
    return b0 * c[i] + b1 * c[i + 1] + b2 * c[i + 2] + b3 * c[i + 3]


def curvature_profile(
    family: str, rng: np.random.Generator, cfg: PathGeneratorConfig, kappa_max: float
) -> np.ndarray:
    """κ (1/m) per integration step of a random path of ``family`` with |κ| <= ``kappa_max``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown path family {family!r}; use one of {', '.join(FAMILIES)}")
    length = float(rng.uniform(*cfg.length_m))
    n = max(2, math.ceil(length / INTEGRATION_STEP_M))
    s = (np.arange(n) + 0.5) * INTEGRATION_STEP_M
    kappa = np.zeros(n)
    if family == "arc":
        kappa[:] = _sign(rng) / _radius(rng, cfg, kappa_max)
    elif family == "s-curve":
        k = _sign(rng) / _radius(rng, cfg, kappa_max)
        # Each half turns by at most 90° and together they leave at least a straight tail.
        arc_len = min(rng.uniform(0.25, 0.5) * math.pi / abs(k), 0.45 * length)
        kappa[s < arc_len] = k
        kappa[(s >= arc_len) & (s < 2 * arc_len)] = -k
    elif family == "corner":
        k = _sign(rng) / _radius(rng, cfg, kappa_max)
        arc_len = min(rng.uniform(*CORNER_ANGLE_RAD) / abs(k), 0.6 * length)
        lead = rng.uniform(0.3, 0.7) * (length - arc_len)
        kappa[(s >= lead) & (s < lead + arc_len)] = k
    elif family == "spiral":
        sign = _sign(rng)
        k0 = 1.0 / _radius(rng, cfg, kappa_max)
        k1 = 1.0 / _radius(rng, cfg, kappa_max)
        kappa[:] = sign * (k0 + (k1 - k0) * s / length)
    elif family == "spline":
        m = max(4, round(length / SPLINE_KNOT_SPACING_M) + 3)
        control = rng.uniform(-kappa_max, kappa_max, m)
        kappa[:] = _bspline(control, n)  # a convex combination of the controls: |κ| <= κ_max
    return kappa


def generate(
    family: str,
    rng: np.random.Generator,
    cfg: PathGeneratorConfig | None = None,
    kappa_max: float | None = None,
) -> GeneratedPath:
    """A random path of ``family`` from the origin heading +x (curvature bound: ``cfg``'s)."""
    cfg = cfg if cfg is not None else PathGeneratorConfig()
    limit = 1.0 / cfg.min_radius_m if kappa_max is None else min(kappa_max, 1.0 / cfg.min_radius_m)
    kappa = curvature_profile(family, rng, cfg, limit)
    points = integrate_curvature(kappa, INTEGRATION_STEP_M)
    return GeneratedPath(family, points, float(np.max(np.abs(kappa))))


def turned(points: np.ndarray, yaw: float) -> np.ndarray:
    """``points`` (N, 2) rotated by ``yaw`` (rad) about the origin."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.asarray(points, float) @ np.array(((c, s), (-s, c)))


def sample_path(
    rng: np.random.Generator,
    cfg: PathGeneratorConfig,
    spacing: float,
    episode: int = 0,
    random_direction: bool = True,
) -> Path2D:
    """One training episode's path: family by weight, parameters under the curriculum, and a
    direction ~ U(-pi, pi) (+x without ``random_direction``)."""
    weights = np.asarray(cfg.weights, float)
    family = cfg.families[int(rng.choice(len(cfg.families), p=weights / weights.sum()))]
    gen = generate(family, rng, cfg, curvature_limit(cfg, episode))
    yaw = float(rng.uniform(-math.pi, math.pi)) if random_direction else 0.0
    # Start heading = the profile's (0 at the origin), turned with the path.
    return Path2D(resample(turned(gen.points, yaw), spacing), name=family, start_yaw=yaw)


def validation_set(cfg: PathGeneratorConfig | None = None) -> list[ValidationPath]:
    """The fixed validation paths: ``VALIDATION_PER_FAMILY`` of each of VALIDATION_FAMILIES.

    Path k is drawn from ``SeedSequence(VALIDATION_ENTROPY).spawn`` child k, so the set never
    changes with the training seeds and no training env (seeded with small integers) draws it.
    """
    cfg = cfg if cfg is not None else PathGeneratorConfig()
    children = np.random.SeedSequence(VALIDATION_ENTROPY).spawn(
        len(VALIDATION_FAMILIES) * VALIDATION_PER_FAMILY
    )
    out = []
    for k, child in enumerate(children):
        family = VALIDATION_FAMILIES[k // VALIDATION_PER_FAMILY]
        gen = generate(family, np.random.default_rng(child), cfg)
        out.append(
            ValidationPath(
                f"val-{k:02d}-{family}",
                family,
                k,
                gen,
                VALIDATION_STARTS_M[k % len(VALIDATION_STARTS_M)],
                0.0,
            )
        )
    return out


MANIFEST = "manifest.csv"
MANIFEST_FIELDS = (
    "file",
    "family",
    "index",
    "length_m",
    "max_curvature_per_m",
    "start_offset_m",
    "start_yaw_rad",
)


def write_validation_set(folder: str | Path, cfg: PathGeneratorConfig | None = None) -> list[Path]:
    """Write :func:`validation_set` as waypoint CSVs (header ``x,y``) and ``manifest.csv``."""
    root = Path(folder)
    (root / "paths").mkdir(parents=True, exist_ok=True)
    written = []
    rows = []
    for v in validation_set(cfg):
        pts = resample(v.path.points, VALIDATION_WAYPOINT_SPACING_M)
        f = root / "paths" / f"{v.name}.csv"
        with f.open("w", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(("x", "y"))
            w.writerows((f"{x:.6f}", f"{y:.6f}") for x, y in pts)
        written.append(f)
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        rows.append(
            (
                f"paths/{f.name}",
                v.family,
                v.index,
                f"{length:.3f}",
                f"{v.path.max_curvature:.4f}",
                f"{v.start_offset_m:+.2f}",
                f"{v.start_yaw_rad:.2f}",
            )
        )
    with (root / MANIFEST).open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(MANIFEST_FIELDS)
        w.writerows(rows)
    return [*written, root / MANIFEST]


def read_manifest(folder: str | Path) -> list[dict[str, str]]:
    """The rows of a validation folder's ``manifest.csv`` (file paths relative to the folder)."""
    f = Path(folder) / MANIFEST
    if not f.is_file():
        raise ConfigError(str(f), "", "validation manifest not found (write_validation_set)")
    with f.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    missing = [k for k in MANIFEST_FIELDS if rows and k not in rows[0]]
    if missing:
        raise ConfigError(str(f), "header", f"missing columns {missing}")
    return rows


#: The committed validation folder of the repository.
VALIDATION_DIR = Path(__file__).resolve().parent / "validation"


@dataclass(frozen=True)
class ValidationScenario:
    """One validation run: a waypoint file and the start beside it (paper Fig. 5)."""

    name: str
    path_file: str
    start_offset_m: float
    start_yaw_rad: float


def validation_scenarios(folder: str | Path = VALIDATION_DIR) -> list[ValidationScenario]:
    """The scenarios of a validation folder's manifest, files as absolute paths, for choosing
    snapshots and seeds (``offboard.evaluation.evaluate(s.path_file, ..., s.start_offset_m)``)."""
    root = Path(folder).resolve()
    out = []
    for n, row in enumerate(read_manifest(root), start=2):
        f = root / row["file"]
        if not f.is_file():
            raise ConfigError(str(root / MANIFEST), f"line {n}", f"{row['file']} not found")
        try:
            offset, yaw = float(row["start_offset_m"]), float(row["start_yaw_rad"])
        except ValueError:
            raise ConfigError(
                str(root / MANIFEST), f"line {n}", "start_offset_m, start_yaw_rad must be numbers"
            ) from None
        out.append(ValidationScenario(f.stem, str(f), offset, yaw))
    return out


def plot_validation_set(folder: str | Path, out: str | Path) -> None:
    """All paths of a validation folder on one figure, each from its start (x-y in metres)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from offboard.paths import read_waypoints

    scenarios = validation_scenarios(folder)
    cols = 5
    rows = math.ceil(len(scenarios) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.6 * rows), squeeze=False)
    for ax, sc in zip(axes.ravel(), scenarios, strict=False):
        pts = read_waypoints(sc.path_file)
        ax.plot(pts[:, 0], pts[:, 1], "g-", lw=1.5)
        ax.plot(0.0, sc.start_offset_m, "ko", ms=3)
        ax.set_title(f"{sc.name} (start {sc.start_offset_m:+.1f} m)", fontsize=7)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
        ax.grid(True, alpha=0.3)
    for ax in axes.ravel()[len(scenarios) :]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
