"""Typed, validated configuration sections loaded from YAML: the foundation every package shares.

A section is a frozen dataclass; a field's allowed range is declared with :func:`bounded`. Loading
rejects unknown keys, wrong types and out-of-range values with a :class:`ConfigError` that names the
file, the dotted key and what is allowed.
"""

from typedconfig.fields import ConfigError, bounded, choice
from typedconfig.loading import load_file, load_section, override, read_yaml

__all__ = ["ConfigError", "bounded", "choice", "load_file", "load_section", "override", "read_yaml"]
