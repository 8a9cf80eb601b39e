"""Loading typed config sections from YAML: unknown keys, wrong types and out-of-range values are
rejected with a :class:`~typedconfig.fields.ConfigError` that names the file, the key and what is
allowed.

A section dataclass with a classmethod ``from_config(value, source, key)`` validates itself (used
for sections whose keys depend on a registry, such as ``{source: NAME, NAME: {...}}``).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

from typedconfig.fields import ConfigError

T = TypeVar("T")


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping, with errors that name the file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "", "file not found (check the path)")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(str(p), "", f"not valid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(str(p), "", f"top level must be a mapping, got {type(data).__name__}")
    return data


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, source: str, key: str, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if len(options) == 1:  # Optional[X]: X's own error, with its full key, is the useful one
            return _coerce(value, options[0], source, key, meta)
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, source, key, meta)
            except ConfigError as exc:
                errors.append(exc.problem)
        raise ConfigError(source, key, " or ".join(errors))
    if dataclasses.is_dataclass(tp) and hasattr(tp, "from_config"):
        # A section whose shape depends on a registry (e.g. a named plug-in and its settings).
        return tp.from_config(value, source, key)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(source, key, f"must be a mapping, got {type(value).__name__}")
        return load_section(value, tp, source, key)
    if origin in (list, tuple):
        (item_tp, *_rest) = typing.get_args(tp) or (Any,)
        if not isinstance(value, list | tuple):
            raise ConfigError(source, key, f"must be a list, got {type(value).__name__}")
        items = [_coerce(v, item_tp, source, f"{key}[{i}]", meta) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        k_tp, v_tp = typing.get_args(tp)
        if not isinstance(value, Mapping):
            raise ConfigError(source, key, f"must be a mapping, got {type(value).__name__}")
        return {
            _coerce(k, k_tp, source, key, {}): _coerce(v, v_tp, source, f"{key}.{k}", meta)
            for k, v in value.items()
        }
    if tp is Any:
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(source, key, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(source, key, f"must be finite, got {value!r}")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, key, f"must be an integer, got {value!r}")
    elif tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"must be true or false, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"must be a string, got {value!r}")
    else:
        raise ConfigError(source, key, f"unsupported field type {_type_name(tp)}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        lo_s = "-inf" if lo is None else repr(lo)
        hi_s = "inf" if hi is None else repr(hi)
        raise ConfigError(source, key, f"{value!r} is out of range; allowed [{lo_s}, {hi_s}]")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(source, key, f"{value!r} is not one of {', '.join(choices)}")
    return value


def load_section(data: Mapping[str, Any], cls: type[T], source: str, prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, validating every key against its field."""
    if not isinstance(data, Mapping):
        raise ConfigError(source, prefix, f"must be a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if key not in fields:
            allowed = ", ".join(sorted(fields))
            raise ConfigError(source, dotted, f"unknown key; allowed keys: {allowed}")
        f = fields[key]
        kwargs[key] = _coerce(value, hints[key], source, dotted, f.metadata)
    for name, f in fields.items():
        if name in kwargs:
            continue
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            dotted = f"{prefix}.{name}" if prefix else name
            raise ConfigError(source, dotted, "required key is missing")
    try:
        obj = cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ConfigError(source, prefix, str(exc)) from exc
    return obj


def load_file(path: str | Path, cls: type[T], section: str | None = None) -> T:
    """Load ``cls`` from a YAML file, optionally from one top-level ``section`` of it."""
    data = read_yaml(path)
    if section is not None:
        data = data.get(section, {})
    return load_section(data, cls, str(path), section or "")


def override(obj: T, source: str, **changes: Any) -> T:
    """Return ``obj`` with validated changes (e.g. from CLI flags, ``source`` names them)."""
    current = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    plain = {k: v for k, v in current.items() if not dataclasses.is_dataclass(v)}
    plain.update({k: v for k, v in changes.items() if v is not None})
    nested = {k: v for k, v in current.items() if dataclasses.is_dataclass(v)}
    built = load_section(plain, type(obj), source)
    return dataclasses.replace(built, **nested) if nested else built
