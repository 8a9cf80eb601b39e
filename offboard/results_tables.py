"""Markdown tables of the results report (pure: run dicts in, lines out).

A run is the dict `salamander eval --json` prints (:meth:`offboard.evaluation.EpisodeResult.summary`):
``completed``, ``reason``, ``rms_cross_track_m``, ``max_cross_track_m``, ``mean_cross_track_m``,
``duration_s``, ``path_length_m`` and ``cycle_rms_cross_track_m``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from offboard.fair_comparison import MATCH_TOLERANCE, StrideMatch

#: The bar every path must meet: completed, RMS and max cross-track at most these (m).
BAR_RMS_M = 0.04
BAR_MAX_M = 0.10
#: The straight-path bars: |signed mean| at most this (m), RMS at most this times the sway floor.
STRAIGHT_MEAN_BAR_M = 0.003
FLOOR_RATIO_BAR = 1.15
#: A seed policy's file name: ``<algorithm>-s<seed>.onnx``.
SEED_FILE = re.compile(r"^(sac-ic|sac)-s(\d+)\.onnx$")

CELL_LEGEND = (
    "Each cell: RMS / max cross-track (cm), completion time (s); a bold reason: the run did not "
    f"complete; ✗: misses the bar (completed, RMS <= {BAR_RMS_M * 100:g} cm, "
    f"max <= {BAR_MAX_M * 100:g} cm)."
)


def parse_seed_file(name: str) -> tuple[str, int] | None:
    """(algorithm, seed) of a seed policy's file name, or None when it is not one."""
    m = SEED_FILE.match(name)
    return (m.group(1), int(m.group(2))) if m else None


def passes_bar(run: Mapping) -> bool:
    """Whether a run completed within the RMS and max bars."""
    return bool(
        run["completed"]
        and run["rms_cross_track_m"] <= BAR_RMS_M
        and run["max_cross_track_m"] <= BAR_MAX_M
    )


def cell(run: Mapping, bar: bool = True) -> str:
    """``RMS / max, time`` of a run (cm, s), its reason in bold when incomplete, ✗ off the bar."""
    text = (
        f"{run['rms_cross_track_m'] * 100:.2f} / {run['max_cross_track_m'] * 100:.1f}, "
        f"{run['duration_s']:.1f} s"
    )
    if not run["completed"]:
        text = f"**{run['reason']}** {text}"
    if bar and not passes_bar(run):
        text += " ✗"
    return text


def _spread(values: Sequence[float], scale: float = 100.0, digits: int = 2) -> str:
    lo, hi = min(values) * scale, max(values) * scale
    mean = sum(values) / len(values) * scale
    return f"{mean:.{digits}f} ({lo:.{digits}f}-{hi:.{digits}f})"


def seed_verdicts(
    runs: Mapping[tuple[int, str], Mapping], seeds: Sequence[int], paths: Sequence[str]
) -> dict[int, bool]:
    """Per seed, whether it meets the bar on every path (``runs[(seed, path)]``)."""
    return {s: all(passes_bar(runs[(s, p)]) for p in paths) for s in seeds}


def seed_table(
    algo: str,
    runs: Mapping[tuple[int, str], Mapping],
    seeds: Sequence[int],
    paths: Sequence[str],
    shipped: int | None = None,
) -> list[str]:
    """Markdown: ``algo``'s seeds (columns) on every path (rows), each path's mean and min-max
    over the seeds, the bar verdict per seed and the count of seeds that pass."""
    names = [f"s{s}" + (" (shipped)" if s == shipped else "") for s in seeds]
    lines = [
        f"| {algo}: path | "
        + " | ".join(names)
        + " | completed | RMS, mean (min-max) | max, mean (min-max) | time (s), mean (min-max) |",
        "|---" * (len(seeds) + 5) + "|",
    ]
    for p in paths:
        rs = [runs[(s, p)] for s in seeds]
        lines.append(
            f"| {p} | "
            + " | ".join(cell(r) for r in rs)
            + f" | {sum(bool(r['completed']) for r in rs)}/{len(rs)}"
            + f" | {_spread([r['rms_cross_track_m'] for r in rs])}"
            + f" | {_spread([r['max_cross_track_m'] for r in rs], digits=1)}"
            + f" | {_spread([r['duration_s'] for r in rs], 1.0, 1)} |"
        )
    ok = seed_verdicts(runs, seeds, paths)
    lines.append(
        "| **passes the bar on every path** | "
        + " | ".join("yes" if ok[s] else "**no**" for s in seeds)
        + " |" * 4
        + " |"
    )
    return [
        *lines,
        "",
        f"{algo}: {sum(ok.values())} of {len(seeds)} seed(s) pass the bar on every path.",
        "",
    ]


def robustness_table(
    labels: Sequence[str],
    controllers: Sequence[str],
    runs: Mapping[tuple[str, str], Mapping],
) -> list[str]:
    """Markdown: one row per perturbation (``runs[(label, controller)]``), one column per
    controller, and whether the first controller stays within the bar."""
    first = controllers[0]
    lines = [
        "| perturbation | " + " | ".join(controllers) + f" | {first} within the bar |",
        "|---" * (len(controllers) + 2) + "|",
    ]
    for label in labels:
        cells = [cell(runs[(label, c)]) for c in controllers]
        verdict = "yes" if passes_bar(runs[(label, first)]) else "**no**"
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {verdict} |")
    return [*lines, ""]


def beats(ref: Mapping, other: Mapping, tol: float = MATCH_TOLERANCE) -> str:
    """Whether run ``ref`` has the lower RMS at equal (within ``tol``) or shorter completion time:
    ``yes``, or ``no`` with the reason."""
    if not ref["completed"]:
        return "no (incomplete)"
    if not other["completed"]:
        return "yes (the other did not complete)"
    if ref["duration_s"] > other["duration_s"] * (1.0 + tol):
        return "no (slower)"
    if ref["rms_cross_track_m"] >= other["rms_cross_track_m"]:
        return "no (higher RMS)"
    return "yes"


def match_text(m: StrideMatch) -> str:
    """A stride search in words: the stride, the time reached against the target."""
    found = f"stride {m.stride * 1000:.0f} mm: {m.value:.1f} s for {m.target:.1f} s "
    found += f"({m.relative_error * 100:+.1f} %)"
    return found + (", matched" if m.matched else ", **not matched** (closest shown)")


def fair_table(
    runs: Mapping[str, Mapping],
    matches: Mapping[str, StrideMatch],
    reference: str = "sac-ic",
) -> list[str]:
    """Markdown: every run of one path (label -> run) with its raw and gait-cycle-averaged RMS,
    the stride search of the speed-matched ones, and whether ``reference`` beats it."""
    lines = [
        "| controller | completed | time (s) | RMS (cm) | cycle-averaged RMS (cm) | max (cm) "
        f"| speed match | {reference} lower RMS at equal or shorter time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    ref = runs.get(reference)
    wins = []
    for label, r in runs.items():
        done = "yes" if r["completed"] else f"**{r['reason']}**"
        m = matches.get(label)
        verdict = "" if label == reference or ref is None else beats(ref, r)
        if verdict:
            wins.append(verdict.startswith("yes"))
        lines.append(
            f"| {label} | {done} | {r['duration_s']:.1f} | {r['rms_cross_track_m'] * 100:.2f}"
            f" | {r.get('cycle_rms_cross_track_m', float('nan')) * 100:.2f}"
            f" | {r['max_cross_track_m'] * 100:.1f} | {match_text(m) if m else ''} | {verdict} |"
        )
    lines.append("")
    if wins:
        every = "**yes**" if all(wins) else "**no**"
        lines += [
            f"{reference} has the lower RMS at equal or shorter time than every other run: "
            f"{every} ({sum(wins)} of {len(wins)}).",
            "",
        ]
    return lines


@dataclass(frozen=True)
class Floor:
    """An open-loop sway floor: how it was walked, its speed against the target, its RMS (m)."""

    source: str
    speed_mps: float
    target_mps: float
    rms_m: float

    @property
    def matched(self) -> bool:
        """Whether its speed is within the match tolerance of the target."""
        return abs(self.speed_mps - self.target_mps) <= MATCH_TOLERANCE * self.target_mps


def floor_text(f: Floor) -> str:
    """A floor in words: source, speed against the target, RMS."""
    state = "matched" if f.matched else "**not matched** (closest)"
    return (
        f"{f.source}: {f.rms_m * 100:.2f} cm at {f.speed_mps:.3f} m/s for "
        f"{f.target_mps:.3f} m/s ({state})"
    )


def straight_bar(run: Mapping, floors: Sequence[Floor]) -> list[str]:
    """The straight-path verdicts of ``run``: |signed mean| against its bar, and RMS against
    FLOOR_RATIO_BAR times the first of ``floors`` whose speed matches."""
    mean = abs(run["mean_cross_track_m"])
    ok_mean = mean <= STRAIGHT_MEAN_BAR_M
    lines = [
        f"- |mean| {mean * 100:.2f} cm against the bar {STRAIGHT_MEAN_BAR_M * 100:g} cm: "
        + ("**passes**" if ok_mean else "**fails**")
    ]
    floor = next((f for f in floors if f.matched), None)
    if floor is None:
        lines.append(
            f"- RMS {run['rms_cross_track_m'] * 100:.2f} cm against {FLOOR_RATIO_BAR:g}x the "
            "sway floor: **undetermined** (no open-loop walk reached the speed within "
            f"{MATCH_TOLERANCE * 100:g} %)"
        )
    else:
        ratio = run["rms_cross_track_m"] / floor.rms_m
        lines.append(
            f"- RMS {run['rms_cross_track_m'] * 100:.2f} cm / floor {floor.rms_m * 100:.2f} cm "
            f"({floor.source}) = {ratio:.2f} against the bar {FLOOR_RATIO_BAR:g}: "
            + ("**passes**" if ratio <= FLOOR_RATIO_BAR else "**fails**")
        )
    return lines
