"""Field helpers of typed config sections: the allowed range or choices of a field, and the error.

Standard library only, so the wire layer can declare its config sections without YAML.
"""

from __future__ import annotations

import dataclasses
from typing import Any


class ConfigError(ValueError):
    """A configuration or description file is invalid; names the file, the key and what is allowed."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {problem}")


def bounded(default: Any, lo: float | None = None, hi: float | None = None, **kw: Any) -> Any:
    """A dataclass field with an inclusive allowed range [lo, hi] (either bound may be open)."""
    if isinstance(default, list | dict):
        value = default
        kw["default_factory"] = lambda: type(value)(value)
    else:
        kw["default"] = default
    return dataclasses.field(metadata={"lo": lo, "hi": hi}, **kw)


def choice(default: str, options: tuple[str, ...]) -> Any:
    """A string field whose value must be one of ``options``."""
    return dataclasses.field(default=default, metadata={"choices": options})
