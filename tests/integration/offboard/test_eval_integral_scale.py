"""`salamander eval --integral-scale`: the shipped SAC-IC in the closed loop with its integral
input scaled, and the flag refused where it means nothing."""

from __future__ import annotations

import json

import pytest

from offboard.evaluation import evaluate
from offboard.simulated_config import load_simulated_config
from salamander.cli import main


def _commands(scale: float | None) -> list:
    res = evaluate(
        "straight", "sac-ic", load_simulated_config(), seconds_max=6.0, integral_scale=scale
    )
    return [tuple(c) for c in res.commands]


def test_a_scale_of_one_walks_as_the_policy_alone():
    assert _commands(1.0) == _commands(None)


def test_without_its_integral_input_the_policy_commands_otherwise():
    assert _commands(0.0) != _commands(1.0)


def test_the_json_says_which_scale_ran(capsys):
    argv = ["eval", "--path", "straight", "--controller", "sac-ic", "--seconds-max", "1"]
    main([*argv, "--integral-scale", "0", "--json"])
    assert json.loads(capsys.readouterr().out)["integral_scale"] == 0.0


def test_a_controller_without_an_integral_term_exits_2_naming_the_flag(capsys):
    argv = ["eval", "--path", "straight", "--controller", "pi", "--integral-scale", "0"]
    assert main([*argv, "--seconds-max", "1", "--json"]) == 2
    err = capsys.readouterr().err
    assert "--integral-scale" in err and "'pi' reads no integral term" in err


@pytest.mark.parametrize("value", ["-1", "11", "nan", "half"])
def test_a_scale_outside_zero_to_ten_exits_2(value: str, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--path", "straight", "--controller", "sac-ic", "--integral-scale", value])
    assert exc.value.code == 2 and "--integral-scale" in capsys.readouterr().err
