"""--json, --log and --seconds-max mean the same on every subcommand that has them."""

from __future__ import annotations

import argparse

import pytest

from salamander.cli import build_parser

WITH_SECONDS_MAX = ("eval", "offboard", "demo")
WITH_LOG = ("onboard", "offboard", "demo")
WITH_JSON = ("monitor", "replay", "walk", "doctor", "eval", "scan", "offboard", "demo")


def subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser(name)
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def option(name: str, flag: str) -> argparse.Action:
    return next(a for a in subparser(name)._actions if flag in a.option_strings)


@pytest.mark.parametrize("name", WITH_SECONDS_MAX)
def test_seconds_max_refuses_zero_and_defaults_to_the_config(name: str, capsys) -> None:
    act = option(name, "--seconds-max")
    assert act.default is None and "loop.seconds_max" in act.help
    with pytest.raises(SystemExit) as info:
        subparser(name).parse_args(["--seconds-max", "0"])
    assert info.value.code == 2
    assert "--seconds-max" in capsys.readouterr().err


@pytest.mark.parametrize("name", WITH_LOG)
def test_log_takes_a_directory(name: str) -> None:
    act = option(name, "--log")
    assert act.metavar == "DIR" and act.default is None and act.help


@pytest.mark.parametrize("name", WITH_JSON)
def test_json_is_a_switch_with_help(name: str) -> None:
    act = option(name, "--json")
    assert act.default is False and act.nargs == 0 and "JSON" in act.help
