"""The mocap source interface: newest sample per body, kept under a lock by a background reader.

Every source (Qualisys, libmotioncapture systems, replay, the simulator's stream) implements
:class:`MocapSource`; sources are created by name with :func:`make_source` (or a :class:`MocapConfig`
section), which imports the vendor library only when that source is asked for.
"""

from __future__ import annotations

import dataclasses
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
from typedconfig.registry import Entry, Registry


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
    #: Whether the source tracks a rigid body on the robot, whose calibrated offset to the trunk
    #: frame (the calibration file's mocap section) applies; False for a stream of the trunk frame.
    rigid_body: ClassVar[bool] = True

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
# Vendor libraries load only when a source of that kind is made; the extra installs them.
SOURCES: Registry[type[MocapSource]] = Registry(
    "mocap source",
    {
        "push": Entry("offboard.mocap.base:PushSource", "offboard.mocap.base:PushConfig"),
        "qualisys": Entry(
            "offboard.mocap.qualisys:QualisysSource",
            "offboard.mocap.qualisys:QualisysConfig",
            extra="mocap",
        ),
        "motioncapture": Entry(
            "offboard.mocap.motioncapture_source:MotionCaptureSource",
            "offboard.mocap.motioncapture_source:MotionCaptureConfig",
            extra="mocap",
        ),
        "replay": Entry("offboard.mocap.replay:ReplaySource", "offboard.mocap.replay:ReplayConfig"),
        "sim": Entry(
            "offboard.mocap.zenoh_stream:SimSource", "offboard.mocap.zenoh_stream:SimSourceConfig"
        ),
    },
)


def _config_error(config_source: str, key: str) -> Callable[[str], ConfigError]:
    return lambda message: ConfigError(config_source, key, message)


def register_source(
    name: str, target: str, config: str | type | None = None, extra: str | None = None
) -> None:
    """Register a source class (``"module:Class"``) and its config class under ``name``."""
    SOURCES.register(name, target, config, extra)


def source_class(name: str, config_source: str = "mocap config") -> type[MocapSource]:
    """Import and return the source class registered as ``name``."""
    return SOURCES.get(name, _config_error(config_source, "source"))


def source_config_class(name: str, config_source: str = "mocap config") -> type[Any]:
    """The config dataclass of source ``name`` (declared by its entry, else its ``config_class``)."""
    error = _config_error(config_source, "source")
    return SOURCES.config_class(name, error) or SOURCES.get(name, error).config_class


def make_source(name: str, config_source: str = "mocap config", **cfg: Any) -> MocapSource:
    """Create (not start) the source ``name`` from config keys, validated against its config class."""
    config = load_section(
        cfg, source_config_class(name, config_source), config_source, f"mocap.{name}"
    )
    return source_class(name, config_source)(config)


@dataclass(frozen=True)
class MocapConfig:
    """Which source the robot's pose comes from and that source's settings.

    In YAML ``{source: NAME, NAME: {...keys...}}``: the keys are validated against the config
    class of the source registered as NAME; ``settings`` is None when the file gives none (the
    source's defaults).
    """

    source: str = "sim"
    settings: Any = None

    @classmethod
    def from_config(cls, data: Any, config_source: str, key: str = "mocap") -> MocapConfig:
        """Validate ``{source: NAME, NAME: {...}}`` (the typedconfig hook of this section)."""
        if not isinstance(data, Mapping):
            raise ConfigError(config_source, key, f"must be a mapping, got {type(data).__name__}")
        if "source" not in data:
            raise ConfigError(
                config_source,
                f"{key}.source",
                f"required key is missing; one of {', '.join(SOURCES.names())}",
            )
        name = data["source"]
        if not isinstance(name, str):
            raise ConfigError(config_source, f"{key}.source", f"must be a string, got {name!r}")
        extra = set(data) - {"source", name}
        if extra:
            raise ConfigError(
                config_source,
                f"{key}.{sorted(extra)[0]}",
                f"unknown key; allowed keys: source, {name}",
            )
        config_cls = source_config_class(name, config_source)
        raw = data.get(name)
        settings = (
            None if raw is None else load_section(raw, config_cls, config_source, f"{key}.{name}")
        )
        return cls(name, settings)

    def resolved(self) -> Any:
        """The source's settings, or its config class's defaults when none were given."""
        if self.settings is not None:
            return self.settings
        return source_config_class(self.source)()

    def make(self) -> MocapSource:
        """Create (not start) the configured source."""
        return source_class(self.source)(self.resolved())


def make_source_from_mapping(data: Mapping[str, Any], config_source: str) -> MocapSource:
    """Create a source from a mapping ``{"source": NAME, NAME: {...keys...}}`` (a YAML section)."""
    return MocapConfig.from_config(data, config_source).make()


def finite_pose(position: np.ndarray, quaternion: np.ndarray) -> bool:
    """True when every coordinate is finite and the quaternion has a usable norm."""
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quaternion))):
        return False
    return (
        math.isfinite(float(np.linalg.norm(quaternion)))
        and float(np.linalg.norm(quaternion)) > 1e-6
    )
