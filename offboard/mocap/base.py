"""The mocap source interface: newest sample per body, kept under a lock by a background reader.

Every source (Qualisys, libmotioncapture systems, replay, the simulator's stream) implements
:class:`MocapSource`; sources are created by name with :func:`make_source`, which imports the
vendor library only when that source is asked for.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import Any, ClassVar

import numpy as np

from hal.errors import HalError
from hal.rotations import quat_mul, quat_normalize, quat_rotate
from hal.types import MocapSample
from typedconfig import ConfigError, bounded, load_section


class MocapError(HalError):
    """A mocap source failed in a way that is not a plain I/O error."""


class UnknownBodyError(MocapError, LookupError):
    """The configured rigid body is not defined in the mocap system; lists the bodies it has."""


def _vector(values: list[float], n: int, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a list of {n} finite numbers, got {values!r}")
    return v


@dataclass(frozen=True)
class TrunkOffset:
    """Fixed pose of the trunk frame in the rigid-body frame (from calibration): metres, (w, x, y, z)."""

    translation: list[float] = bounded([0.0, 0.0, 0.0], -2.0, 2.0)
    quaternion: list[float] = bounded([1.0, 0.0, 0.0, 0.0], -1.0, 1.0)

    def __post_init__(self) -> None:
        _vector(self.translation, 3, "translation")
        q = _vector(self.quaternion, 4, "quaternion")
        if abs(float(np.linalg.norm(q)) - 1.0) > 1e-3:
            raise ValueError(f"quaternion must have unit norm, got norm {np.linalg.norm(q):.6f}")

    def apply(self, sample: MocapSample) -> MocapSample:
        """Turn a rigid-body pose into the trunk pose: p + R t, q * q_offset."""
        if not sample.tracked:
            return sample
        t = np.asarray(self.translation, dtype=float)
        q_off = quat_normalize(np.asarray(self.quaternion, dtype=float))
        position = sample.position + quat_rotate(sample.quaternion, t)
        quaternion = quat_normalize(quat_mul(sample.quaternion, q_off))
        return dataclasses.replace(sample, position=position, quaternion=quaternion)


@dataclass(frozen=True)
class SourceCounters:
    """What a source has seen since start: samples, untracked dropouts, malformed frames."""

    samples: int = 0
    dropouts: int = 0
    malformed: int = 0


class MocapSource(ABC):
    """Base of every mocap source: lifecycle, newest sample per body, trunk offset, counters.

    Subclasses implement ``_start`` (connect, then start the reader thread or loop; raise on
    failure) and ``_stop`` (stop and join it), and call :meth:`_publish` from the reader.
    """

    config_class: ClassVar[type[Any]]

    def __init__(self, body: str, trunk_offset: TrunkOffset | None = None) -> None:
        self.body = body
        self._trunk_offset = trunk_offset
        self._cond = threading.Condition()
        self._latest: dict[str, MocapSample] = {}
        self._counts = {"samples": 0, "dropouts": 0, "malformed": 0}
        self._listeners: list[Callable[[MocapSample], None]] = []
        self._running = False
        self._error: BaseException | None = None

    # lifecycle -------------------------------------------------------------------------------
    def start(self) -> None:
        """Connect and start receiving; raises DriverIOError/DriverTimeoutError/UnknownBodyError."""
        if self._running:
            return
        self._error = None
        self._start()
        self._running = True

    def stop(self) -> None:
        """Stop receiving and join the reader; safe to call any number of times."""
        if not self._running:
            return
        self._running = False
        self._stop()
        with self._cond:
            self._cond.notify_all()

    @property
    def running(self) -> bool:
        """True between a successful start() and stop()."""
        return self._running

    @property
    def error(self) -> BaseException | None:
        """The error that ended the reader early (e.g. the server disconnected), if any."""
        return self._error

    def __enter__(self) -> MocapSource:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # reading ---------------------------------------------------------------------------------
    def latest(self, body: str | None = None) -> MocapSample | None:
        """Newest sample of ``body`` (default: the configured robot body), or None if none yet."""
        with self._cond:
            return self._latest.get(self.body if body is None else body)

    def bodies(self) -> tuple[str, ...]:
        """Names of the bodies seen so far."""
        with self._cond:
            return tuple(sorted(self._latest))

    def counters(self) -> SourceCounters:
        """A snapshot of the counters."""
        with self._cond:
            return SourceCounters(**self._counts)

    def wait_for_sample(
        self,
        body: str | None = None,
        timeout: float = 5.0,
        predicate: Callable[[MocapSample], bool] | None = None,
    ) -> MocapSample | None:
        """Block until a sample of ``body`` satisfying ``predicate`` is stored; None on timeout."""
        name = self.body if body is None else body

        def matching() -> MocapSample | None:
            s = self._latest.get(name)
            return s if s is not None and (predicate is None or predicate(s)) else None

        def ready() -> bool:
            return matching() is not None or self._error is not None or not self._running

        with self._cond:
            self._cond.wait_for(ready, timeout)
            return matching()

    def add_listener(self, callback: Callable[[MocapSample], None]) -> None:
        """Call ``callback(sample)`` from the reader thread for every stored sample (e.g. logging)."""
        self._listeners.append(callback)

    # for subclasses --------------------------------------------------------------------------
    def _publish(self, sample: MocapSample) -> None:
        """Store ``sample`` as the newest of its body (applying the trunk offset to the robot body)."""
        tracked = sample.tracked and finite_pose(sample.position, sample.quaternion)
        if not tracked:
            sample = MocapSample.untracked(sample.body, sample.t_capture, sample.t_receive)
        elif self._trunk_offset is not None and sample.body == self.body:
            sample = self._trunk_offset.apply(sample)
        with self._cond:
            self._latest[sample.body] = sample
            self._counts["samples"] += 1
            if not tracked:
                self._counts["dropouts"] += 1
            self._cond.notify_all()
        for callback in self._listeners:
            callback(sample)

    def _count_malformed(self) -> None:
        with self._cond:
            self._counts["malformed"] += 1

    def _fail(self, error: BaseException) -> None:
        """Record that the reader ended with ``error`` and wake waiters."""
        with self._cond:
            self._error = error
            self._cond.notify_all()

    @abstractmethod
    def _start(self) -> None: ...

    @abstractmethod
    def _stop(self) -> None: ...


@dataclass(frozen=True)
class PushConfig:
    """Config of a :class:`PushSource`."""

    body: str = "salamander"
    trunk_offset: TrunkOffset | None = None


class PushSource(MocapSource):
    """A source fed by other code calling :meth:`push` (the hook for the simulator's zenoh stream)."""

    config_class = PushConfig

    def __init__(self, config: PushConfig | None = None) -> None:
        config = config or PushConfig()
        super().__init__(config.body, config.trunk_offset)

    def push(self, sample: MocapSample) -> None:
        """Store ``sample`` as the newest of its body; ignored unless the source is started."""
        if self.running:
            self._publish(sample)

    def _start(self) -> None:
        pass

    def _stop(self) -> None:
        pass


# registry ------------------------------------------------------------------------------------
# name -> "module:Class"; vendor libraries load only when a source of that kind is made.
SOURCES: dict[str, str] = {
    "push": "offboard.mocap.base:PushSource",
    "qualisys": "offboard.mocap.qualisys:QualisysSource",
    "motioncapture": "offboard.mocap.motioncapture_source:MotionCaptureSource",
    "replay": "offboard.mocap.replay:ReplaySource",
    "sim": "offboard.mocap.zenoh_stream:SimSource",
}


def register_source(name: str, target: str) -> None:
    """Register a source class by ``"module:Class"`` path under ``name`` (e.g. the ``sim`` source)."""
    SOURCES[name] = target


def source_class(name: str, config_source: str = "mocap config") -> type[MocapSource]:
    """Import and return the source class registered as ``name``."""
    try:
        target = SOURCES[name]
    except KeyError:
        known = ", ".join(sorted(SOURCES))
        raise ConfigError(
            config_source, "source", f"unknown mocap source {name!r}; known sources: {known}"
        ) from None
    module_name, _, cls_name = target.partition(":")
    return getattr(importlib.import_module(module_name), cls_name)


def make_source(name: str, config_source: str = "mocap config", **cfg: Any) -> MocapSource:
    """Create (not start) the source ``name`` from config keys, validated against its config class."""
    cls = source_class(name, config_source)
    config = load_section(cfg, cls.config_class, config_source, f"mocap.{name}")
    return cls(config)


def make_source_from_mapping(data: Mapping[str, Any], config_source: str) -> MocapSource:
    """Create a source from a mapping ``{"source": NAME, NAME: {...keys...}}`` (a YAML section)."""
    if "source" not in data:
        raise ConfigError(
            config_source,
            "mocap.source",
            f"required key is missing; one of {', '.join(sorted(SOURCES))}",
        )
    name = data["source"]
    extra = set(data) - {"source", name}
    if extra:
        raise ConfigError(
            config_source, f"mocap.{sorted(extra)[0]}", f"unknown key; allowed keys: source, {name}"
        )
    section = data.get(name) or {}
    return make_source(str(name), config_source, **section)


def finite_pose(position: np.ndarray, quaternion: np.ndarray) -> bool:
    """True when every coordinate is finite and the quaternion has a usable norm."""
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quaternion))):
        return False
    return (
        math.isfinite(float(np.linalg.norm(quaternion)))
        and float(np.linalg.norm(quaternion)) > 1e-6
    )
