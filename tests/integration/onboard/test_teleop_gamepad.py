"""`salamander teleop --gamepad CAPTURE` against a running onboard: a recorded event sequence
arms the robot, walks while the deadman is held, stops when it is released, and e-stops."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.integration.onboard.conftest import free_port
from tests.integration.onboard.test_onboard_cli import START_TIMEOUT_S, Onboard, salamander
from tests.unit.offboard.gamepad.capture import (
    ABS_Y,
    BTN_EAST,
    BTN_START,
    BTN_TL,
    EV_ABS,
    EV_KEY,
    EV_SYN,
    record,
)

pytestmark = pytest.mark.hil


@pytest.fixture(scope="module")
def onboard() -> Iterator[str]:
    ep = f"tcp/127.0.0.1:{free_port()}"
    ob = Onboard(["--driver", "mujoco", "--robot-id", "padtest", "--zenoh-listen", ep])
    if not ob.ready.wait(START_TIMEOUT_S):
        ob.stop()
        pytest.fail(f"onboard did not get ready:\n{''.join(ob.stderr)}")
    yield ep
    assert ob.stop() == 0, "".join(ob.stderr)


def test_deadman_walks_release_stops_and_the_estop_button_latches(onboard, tmp_path: Path) -> None:
    f = tmp_path / "pad.events"
    f.write_bytes(
        record(
            (50.0, EV_KEY, BTN_START, 1),  # arm
            (50.1, EV_KEY, BTN_START, 0),
            (51.0, EV_ABS, ABS_Y, -32768),  # stick fully forward
            (51.0, EV_KEY, BTN_TL, 1),  # deadman held
            (53.5, EV_KEY, BTN_TL, 0),  # released -> STOP
            (55.0, EV_KEY, BTN_EAST, 1),  # e-stop
            (55.1, EV_KEY, BTN_EAST, 0),
            (56.0, EV_SYN, 0, 0),
        )
    )
    out = salamander(
        "teleop", "--gamepad", str(f), "--robot-id", "padtest", "--zenoh-connect", onboard,
        timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    modes = summary["modes_seen"]
    assert "WALK" in modes
    walk = modes.index("WALK")
    assert "SAFE_STOP" in modes[walk:]
    assert modes[-1] == "ESTOP"
    assert (
        salamander(
            "estop", "--reset", "--robot-id", "padtest", "--zenoh-connect", onboard
        ).returncode
        == 0
    )


def test_a_missing_device_is_a_clear_error(onboard, tmp_path: Path) -> None:
    out = salamander("teleop", "--gamepad", str(tmp_path / "nope"), "--zenoh-connect", onboard)
    assert out.returncode == 2
    assert "cannot open the gamepad" in out.stderr and "nope" in out.stderr


def test_a_bad_mapping_names_its_file_and_key(onboard, tmp_path: Path) -> None:
    bad = tmp_path / "pad.yaml"
    bad.write_text(
        "axes: {}\nbuttons: {deadman: BTN_TL, estop: BTN_EAST, arm: BTN_START, reset: BTN_SELECT}\n"
    )
    f = tmp_path / "pad.events"
    f.write_bytes(record((1.0, EV_SYN, 0, 0)))
    out = salamander(
        "teleop", "--gamepad", str(f), "--gamepad-map", str(bad), "--zenoh-connect", onboard
    )
    assert out.returncode == 2
    assert "pad.yaml" in out.stderr and "axes.stride" in out.stderr
