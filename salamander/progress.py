"""Talking to people: a live progress line on a terminal, plain periodic lines otherwise, and a
summary table with units. JSON output never goes through here.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO

PLAIN_EVERY_S = 5.0
TTY_EVERY_S = 0.2


def eta_text(done: float, total: float, elapsed_s: float) -> str:
    """Remaining time from the rate so far, as ``m:ss`` (``?`` before 1 % is done: too early
    to extrapolate)."""
    if total <= 0.0 or elapsed_s <= 0.0 or done < 0.01 * total:
        return "?"
    left = max(total - done, 0.0) * elapsed_s / done
    return clock_text(left)


def clock_text(seconds: float) -> str:
    """``m:ss`` (``h:mm:ss`` from an hour)."""
    s = max(round(seconds), 0)
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def bar_text(fraction: float, width: int = 20) -> str:
    """``[#####.....]`` for ``fraction`` in [0, 1] (clipped)."""
    f = min(max(fraction, 0.0), 1.0)
    n = round(f * width)
    return "[" + "#" * n + "." * (width - n) + "]"


class Progress:
    """Shows ``update(text)`` calls: on a terminal one line redrawn in place (at most every
    ``TTY_EVERY_S``), elsewhere one plain line every ``plain_every_s``. ``close()`` ends the line.

    ``now`` is injectable so the rate limit is testable without sleeping.
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        plain_every_s: float = PLAIN_EVERY_S,
        now: Callable[[], float] = time.monotonic,
        tty: bool | None = None,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self.every_s = TTY_EVERY_S if self.tty else plain_every_s
        self._now = now
        self._last: float | None = None
        self._drawn = False
        self.lines = 0

    def due(self) -> bool:
        """True when the next ``update`` would be shown (so callers can skip building text)."""
        return self._last is None or self._now() - self._last >= self.every_s

    def update(self, text: str, force: bool = False) -> bool:
        """Show ``text`` if due (or ``force``); True when it was written."""
        t = self._now()
        if not force and self._last is not None and t - self._last < self.every_s:
            return False
        self._last = t
        if self.tty:
            self.stream.write("\r\x1b[2K" + text)
            self._drawn = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self.lines += 1
        return True

    def close(self) -> None:
        """End the redrawn line (so what follows starts on a line of its own)."""
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


Row = tuple[str, Any, str]


def fmt_value(value: Any, unit: str) -> str:
    """A value with its unit: floats with a precision fitting the unit, None as ``-``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        digits = {
            "cm": 1,
            "s": 1,
            "m/s": 3,
            "m": 2,
            "%": 0,
            "rad/s": 3,
            "cm/m": 2,
            "ms": 2,
            "x": 1,
        }.get(unit, 3)
        text = f"{value:.{digits}f}"
        if float(text) == 0.0:
            text = text.lstrip("-")  # -0.000 reads as a sign that is not there
    else:
        text = str(value)
    return f"{text} {unit}" if unit else text


def table(rows: Sequence[Row], title: str | None = None) -> str:
    """Rows of (label, value, unit) as an aligned two-column table."""
    width = max((len(label) for label, _, _ in rows), default=0)
    lines = [title] if title else []
    lines += [f"  {label:<{width}}  {fmt_value(v, unit)}" for label, v, unit in rows]
    return "\n".join(lines)


def tracking_rows(summary: dict[str, Any]) -> list[Row]:
    """The tracking figures of an eval/demo summary, in cm, s and m/s."""

    def cm(key: str) -> float | None:
        v = summary.get(key)
        return None if v is None else 100.0 * float(v)

    duration = summary.get("duration_s")
    length = summary.get("path_length_m")
    speed = (
        float(length) / float(duration)
        if duration and length and summary.get("completed")
        else None
    )
    return [
        ("completed", bool(summary.get("completed")), ""),
        ("reason", summary.get("reason"), ""),
        ("cross-track RMS", cm("rms_cross_track_m"), "cm"),
        ("cross-track max", cm("max_cross_track_m"), "cm"),
        ("cross-track mean", cm("mean_cross_track_m"), "cm"),
        ("path length", length, "m"),
        ("duration", duration, "s"),
        ("mean speed", speed, "m/s"),
        ("wall time", summary.get("wall_s"), "s"),
    ]


class SimPathProgress:
    """A driver step hook showing a simulated run's progress along a path: fraction of the path,
    simulated time, cross-track now and RMS so far (checked against the wall clock, so it costs
    a clock read per control period between updates)."""

    def __init__(self, path: Any, progress: Progress, label: str = "sim") -> None:
        self.path = path
        self.progress = progress
        self.label = label
        self._trunk: int | None = None
        self._sum2 = 0.0
        self._n = 0
        self._wall0 = time.monotonic()

    def __call__(self, model: Any, data: Any) -> None:
        """Update the line when it is due."""
        p = self.progress
        if not p.due():
            return
        now = time.monotonic()
        if self._trunk is None:
            import mujoco

            self._trunk = max(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk"), 1)
        xy = data.xpos[self._trunk][:2]
        proj = self.path.project(xy)
        self._sum2 += proj.cross_track**2
        self._n += 1
        frac = min(max(proj.s / self.path.length, 0.0), 1.0)
        p.update(
            f"{bar_text(frac)} {100.0 * frac:3.0f}%  sim {clock_text(float(data.time))}"
            f"  cross-track {100.0 * proj.cross_track:.1f} cm"
            f" (RMS {100.0 * (self._sum2 / self._n) ** 0.5:.1f} cm)"
            f"  ETA {eta_text(frac, 1.0, now - self._wall0)}  {self.label}"
        )

    def close(self) -> None:
        """End the line."""
        self.progress.close()


class SimClockProgress:
    """A driver step hook showing simulated seconds done of ``total_s`` (summed over resets of
    the simulation clock) with an ETA."""

    def __init__(self, total_s: float, progress: Progress, label: str = "sim") -> None:
        self.total_s = total_s
        self.progress = progress
        self.label = label
        self._done = 0.0
        self._last_t = 0.0
        self._wall0 = time.monotonic()

    def __call__(self, _model: Any, data: Any) -> None:
        """Count simulated time; update the line when it is due."""
        t = float(data.time)
        self._done += t - self._last_t if t >= self._last_t else t
        self._last_t = t
        if not self.progress.due():
            return
        frac = min(self._done / self.total_s, 1.0) if self.total_s > 0 else 0.0
        self.progress.update(
            f"{bar_text(frac)} {100.0 * frac:3.0f}%  sim {clock_text(self._done)} of "
            f"{clock_text(self.total_s)}  ETA {eta_text(frac, 1.0, time.monotonic() - self._wall0)}"
            f"  {self.label}"
        )

    def close(self) -> None:
        """End the line."""
        self.progress.close()
