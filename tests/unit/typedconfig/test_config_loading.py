"""Typed config sections: unknown keys, wrong types, ranges and missing files name the problem."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from typedconfig import ConfigError, bounded, choice, load_file, load_section


@dataclass(frozen=True)
class Inner:
    gain: float = bounded(1.0, 0.0, 10.0)


@dataclass(frozen=True)
class Outer:
    rate_hz: float = bounded(200.0, 1.0, 1000.0)
    mode: str = choice("peer", ("peer", "client"))
    count: int = bounded(3, 0, 10)
    inner: Inner = field(default_factory=Inner)
    maybe: Inner | None = None


def test_defaults_load_from_an_empty_mapping() -> None:
    assert load_section({}, Outer, "f.yaml") == Outer()


def test_an_unknown_key_is_named_with_the_allowed_keys() -> None:
    with pytest.raises(ConfigError, match=r"f.yaml: rate: unknown key; allowed keys: count, inner"):
        load_section({"rate": 5}, Outer, "f.yaml")


def test_a_wrong_type_is_named() -> None:
    with pytest.raises(ConfigError, match=r"f.yaml: rate_hz: must be a number, got 'fast'"):
        load_section({"rate_hz": "fast"}, Outer, "f.yaml")


def test_an_out_of_range_value_names_the_allowed_range() -> None:
    with pytest.raises(
        ConfigError, match=r"f.yaml: inner.gain: 11.0 is out of range; allowed \[0.0, 10.0\]"
    ):
        load_section({"inner": {"gain": 11.0}}, Outer, "f.yaml")


def test_an_error_inside_an_optional_section_keeps_its_full_key() -> None:
    with pytest.raises(ConfigError, match=r"maybe.gain: -1.0 is out of range"):
        load_section({"maybe": {"gain": -1.0}}, Outer, "f.yaml")


def test_a_choice_lists_the_options() -> None:
    with pytest.raises(ConfigError, match=r"mode: 'router' is not one of peer, client"):
        load_section({"mode": "router"}, Outer, "f.yaml")


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError, match=rf"{missing}: file not found"):
        load_file(missing, Outer)


def test_invalid_yaml_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("rate_hz: [1,\n")
    with pytest.raises(ConfigError, match=rf"{bad}: not valid YAML"):
        load_file(bad, Outer)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_any_number_is_either_accepted_inside_its_range_or_refused(value: float) -> None:
    try:
        cfg = load_section({"rate_hz": value}, Outer, "f.yaml")
    except ConfigError as exc:
        assert "rate_hz" in str(exc)
    else:
        assert 1.0 <= cfg.rate_hz <= 1000.0
