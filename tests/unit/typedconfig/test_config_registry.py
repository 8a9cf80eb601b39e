"""The registry helper: names -> lazily imported plug-ins, errors that list names or the extra."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import pytest

from typedconfig.registry import Entry, Registry, resolve


class UnknownThingError(KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class ThingConfig:
    size: int = 1


def test_a_target_is_imported_only_when_its_name_is_asked_for() -> None:
    sys.modules.pop("json.tool", None)
    reg: Registry[object] = Registry("thing", {"tool": Entry("json.tool:main")})
    assert "json.tool" not in sys.modules
    assert reg.get("tool") is sys.modules["json.tool"].main


def test_an_unknown_name_raises_the_registry_error_listing_the_known_names() -> None:
    reg: Registry[object] = Registry(
        "thing", {"b": Entry(dict), "a": Entry(list)}, error=UnknownThingError
    )
    with pytest.raises(UnknownThingError, match=r"unknown thing 'c'; known things: a, b"):
        reg.get("c")


def test_a_missing_library_names_the_extra_that_installs_it() -> None:
    reg: Registry[object] = Registry(
        "driver", {"warp": Entry("no_such_vendor_lib.bus:Bus", extra="warp")}
    )
    with pytest.raises(KeyError) as err:
        reg.get("warp")
    message = str(err.value)
    assert "'no_such_vendor_lib'" in message
    assert "pip install 'salamander-stack[warp]'" in message


def test_an_entry_declares_its_config_class() -> None:
    reg: Registry[object] = Registry("thing")
    reg.register("t", dict, config=f"{__name__}:ThingConfig")
    assert reg.config_class("t") is ThingConfig
    reg.register("u", dict)
    assert reg.config_class("u") is None


def test_the_caller_may_give_the_error_of_one_lookup() -> None:
    reg: Registry[object] = Registry("thing")
    with pytest.raises(ValueError, match="unknown thing 'x'"):
        reg.get("x", error=ValueError)


def test_registered_names_iterate_sorted_and_answer_membership() -> None:
    reg: Registry[object] = Registry("thing", {"z": Entry(1), "a": Entry(2)})
    assert list(reg) == ["a", "z"]
    assert "z" in reg and "q" not in reg


def test_a_reference_must_be_module_colon_attribute() -> None:
    with pytest.raises(ValueError, match="is not 'module:attr'"):
        resolve("json.tool")
