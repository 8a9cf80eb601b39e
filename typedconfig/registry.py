"""Named plug-ins imported on first use: drivers, controllers, mocap sources (the python-can pattern).

A :class:`Registry` maps a name to ``"module:attr"`` (or to the object itself) and, optionally, to
the config dataclass that object is built from and the extra that installs its libraries. Nothing
is imported until a name is asked for, so a vendor library loads only when its plug-in is used.
An unknown name, or a plug-in whose library is missing, raises the registry's error with a message
that lists the known names or says which extra to install.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: How the install hint names the distribution.
DISTRIBUTION = "salamander-stack"


@dataclass(frozen=True)
class Entry:
    """One registered name: the target, its config class (both ``"module:attr"`` or objects), its extra."""

    target: Any
    config: Any = None
    extra: str | None = None


def resolve(ref: Any) -> Any:
    """The object ``ref`` names: ``"module:attr"`` is imported; anything else is returned as is."""
    if not isinstance(ref, str):
        return ref
    module, sep, attr = ref.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"{ref!r} is not 'module:attr'")
    return getattr(importlib.import_module(module), attr)


class Registry(Generic[T]):
    """Names -> lazily imported targets of one ``kind`` ("driver", "controller", ...).

    ``error`` builds the exception raised for an unknown name or a missing library from its
    message (e.g. a ``KeyError`` subclass, or a ConfigError naming the config file).
    """

    def __init__(
        self,
        kind: str,
        entries: dict[str, Entry] | None = None,
        error: Callable[[str], Exception] = KeyError,
    ) -> None:
        self.kind = kind
        self._entries: dict[str, Entry] = dict(entries or {})
        self._error = error

    def register(
        self, name: str, target: Any, config: Any = None, extra: str | None = None
    ) -> None:
        """Register ``target`` ("module:attr" or the object) under ``name`` (replacing any)."""
        self._entries[name] = Entry(target, config, extra)

    def names(self) -> tuple[str, ...]:
        """The registered names, sorted."""
        return tuple(sorted(self._entries))

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def entry(self, name: str, error: Callable[[str], Exception] | None = None) -> Entry:
        """The entry of ``name``; an unknown name raises ``error`` (default: the registry's)."""
        try:
            return self._entries[name]
        except KeyError:
            make = error or self._error
            raise make(
                f"unknown {self.kind} {name!r}; known {self.kind}s: {', '.join(self.names())}"
            ) from None

    def get(self, name: str, error: Callable[[str], Exception] | None = None) -> T:
        """The target of ``name``, imported on first use."""
        entry = self.entry(name, error)
        target = self._load(name, entry, entry.target, error)
        if target is not entry.target:
            self._entries[name] = Entry(target, entry.config, entry.extra)
        return target

    def config_class(
        self, name: str, error: Callable[[str], Exception] | None = None
    ) -> type | None:
        """The config dataclass the entry of ``name`` declares (None: it takes none)."""
        entry = self.entry(name, error)
        if entry.config is None:
            return None
        config = self._load(name, entry, entry.config, error)
        if config is not entry.config:
            self._entries[name] = Entry(entry.target, config, entry.extra)
        return config

    def _load(
        self, name: str, entry: Entry, ref: Any, error: Callable[[str], Exception] | None
    ) -> Any:
        try:
            return resolve(ref)
        except ModuleNotFoundError as exc:
            hint = (
                f"; install it with: pip install '{DISTRIBUTION}[{entry.extra}]'"
                if entry.extra
                else ""
            )
            make = error or self._error
            raise make(
                f"the {self.kind} {name!r} needs the module {exc.name!r}, which is not "
                f"installed{hint}"
            ) from exc
