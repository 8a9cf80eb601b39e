"""Replay recorded mocap samples (JSON lines) in real time, re-stamped with the local receive time.

Record with ``source.add_listener(JsonlRecorder(path))``; replay with the ``replay`` source. Each
line: ``{"body", "t_capture", "t_receive", "position": [x, y, z], "quaternion": [w, x, y, z],
"tracked"}``; capture times are kept, so the replay has the recording's timing and dropouts.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from offboard.mocap.base import MocapSample, MocapSource, TrunkOffset
from typedconfig import ConfigError, bounded


def sample_to_json(sample: MocapSample) -> str:
    """One JSON line for ``sample`` (NaN written as null)."""

    def num(values: np.ndarray) -> list[float | None]:
        return [float(v) if np.isfinite(v) else None for v in values]

    return json.dumps(
        {
            "body": sample.body,
            "t_capture": sample.t_capture,
            "t_receive": sample.t_receive,
            "position": num(sample.position),
            "quaternion": num(sample.quaternion),
            "tracked": sample.tracked,
        }
    )


def sample_from_json(line: str) -> MocapSample:
    """Parse one JSON line written by :func:`sample_to_json`."""
    d = json.loads(line)

    def arr(values: list[float | None]) -> np.ndarray:
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    return MocapSample(
        str(d["body"]),
        float(d["t_capture"]),
        float(d.get("t_receive", d["t_capture"])),
        arr(d["position"]),
        arr(d["quaternion"]),
        bool(d.get("tracked", True)),
    )


def read_jsonl(path: str | Path) -> list[MocapSample]:
    """All samples of a recording, with errors naming the file and line."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "", "mocap recording not found (check the path)")
    samples = []
    for i, line in enumerate(p.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            samples.append(sample_from_json(line))
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(str(p), f"line {i}", f"not a mocap sample: {exc}") from exc
    return samples


class JsonlRecorder:
    """A source listener that appends every sample to a JSON-lines file (flushed per line)."""

    def __init__(self, path: str | Path) -> None:
        self._file: IO[str] = Path(path).open("a")  # noqa: SIM115 - open until close()
        self._lock = threading.Lock()

    def __call__(self, sample: MocapSample) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.write(sample_to_json(sample) + "\n")
                self._file.flush()

    def close(self) -> None:
        """Close the file."""
        with self._lock:
            self._file.close()


@dataclass(frozen=True)
class ReplayConfig:
    """The recording to play, at what speed, and whether to loop it."""

    path: str = ""
    speed: float = bounded(1.0, 0.01, 100.0)
    loop: bool = False
    body: str = "salamander"
    trunk_offset: TrunkOffset | None = None


class ReplaySource(MocapSource):
    """Plays samples at their recorded capture-time spacing (divided by ``speed``)."""

    config_class = ReplayConfig

    def __init__(
        self, config: ReplayConfig | None = None, samples: Sequence[MocapSample] | None = None
    ) -> None:
        self.config = config or ReplayConfig()
        super().__init__(self.config.body, self.config.trunk_offset)
        self._samples = list(samples) if samples is not None else None
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self.finished = threading.Event()

    def _start(self) -> None:
        samples = self._samples if self._samples is not None else read_jsonl(self.config.path)
        if not samples:
            raise ConfigError(self.config.path or "replay", "", "the recording has no samples")
        self._halt.clear()
        self.finished.clear()
        self._thread = threading.Thread(target=self._play, args=(samples,), daemon=True)
        self._thread.start()

    def _play(self, samples: Iterable[MocapSample]) -> None:
        ordered = sorted(samples, key=lambda s: s.t_capture)
        span = ordered[-1].t_capture - ordered[0].t_capture
        step = span / max(1, len(ordered) - 1) or 0.01
        shift = 0.0  # each loop continues the capture clock, so consumers never see it jump back
        while not self._halt.is_set():
            t0_src, t0 = ordered[0].t_capture, time.monotonic()
            for s in ordered:
                deadline = t0 + (s.t_capture - t0_src) / self.config.speed
                if self._halt.wait(max(0.0, deadline - time.monotonic())):
                    return
                self._publish(
                    MocapSample(
                        s.body,
                        s.t_capture + shift,
                        time.monotonic(),
                        s.position,
                        s.quaternion,
                        s.tracked,
                    )
                )
            if not self.config.loop:
                break
            shift += span + step
        self.finished.set()

    def _stop(self) -> None:
        self._halt.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
