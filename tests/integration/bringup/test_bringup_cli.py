"""`salamander scan`, `jog` and `doctor` against the emulated buses.

The Dynamixel chain is a pseudo-terminal served by the emulator, so the command can run as a
real process; python-can's virtual bus only links buses of one process, so CAN commands run
in-process through the CLI's ``main``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
import yaml

from hal.drivers import dynamixel_protocol as dx
from hal.drivers.can import CanDriver, load_can_config
from hal.emulators.can_motor import emulate_driver_buses
from hal.emulators.dynamixel_chain import EmulatedDynamixelChain
from salamander.cli import main
from tests.cli import salamander

UNKNOWN_ID = 77
REPO = Path(__file__).resolve().parents[3]


def torque_off_everywhere(chain, timeout: float = 2.0) -> bool:
    """Whether the chain ends with torque off; torque-off is a broadcast without a reply, so
    the emulator may apply it a moment after the command returned (an eventual state)."""
    import time

    deadline = time.monotonic() + timeout
    while any(s.torque_on for s in chain.servos.values()):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def knee(robot) -> int:
    return robot.servo_ids[robot.index("LF_knee")]


@pytest.fixture
def chain_without_knee(robot):
    """A chain where LF_knee's servo is missing and an id robot.yaml does not know answers."""
    ids = (*(i for i in robot.servo_ids if i != knee(robot)), UNKNOWN_ID)
    with EmulatedDynamixelChain(ids) as emu:
        yield emu


@pytest.fixture
def full_chain(robot):
    with EmulatedDynamixelChain(robot.servo_ids) as emu:
        yield emu


# --- scan ------------------------------------------------------------------------------------
def test_dynamixel_scan_json_lists_found_missing_and_unexpected(chain_without_knee):
    proc = salamander("scan", "--driver", "dynamixel", "--port", chain_without_knee.port, "--json")
    assert proc.returncode == 1, proc.stderr
    result = json.loads(proc.stdout)
    assert set(result) == {"found", "missing", "unexpected"}
    assert result["missing"] == ["LF_knee"]
    assert result["unexpected"] == [UNKNOWN_ID]
    rows = {r["id"]: r for r in result["found"]}
    assert rows[10]["joint"] == "LF_yaw"
    assert rows[10]["model_number"] == dx.XM430_W350_MODEL
    assert rows[10]["firmware"] == 46
    assert rows[10]["voltage_v"] == pytest.approx(12.0)
    assert rows[UNKNOWN_ID]["joint"] is None


def test_dynamixel_scan_text_names_the_missing_joint_and_the_unknown_id(chain_without_knee):
    proc = salamander("scan", "--driver", "dynamixel", "--port", chain_without_knee.port)
    assert proc.returncode == 1
    assert "missing" in proc.stdout and "LF_knee" in proc.stdout
    assert f"unexpected ids (not in robot.yaml): {UNKNOWN_ID}" in proc.stdout


def test_scan_exits_0_when_nothing_is_missing(full_chain, capsys):
    assert main(["scan", "--driver", "dynamixel", "--port", full_chain.port, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["missing"], result["unexpected"]) == ([], [])
    assert len(result["found"]) == 19


@pytest.fixture
def can_rig(robot, tmp_path):
    """Emulated MIT motors on two virtual channels, LF_knee silent, an unknown motor id 77."""
    cfg = load_can_config(robot)
    joints = {n: dataclasses.asdict(j) for n, j in cfg.joints.items()}
    buses_yaml = tmp_path / "buses.yaml"
    buses_yaml.write_text(
        yaml.safe_dump({"can": {"joints": joints, "interface": "virtual", "reply_timeout": 0.05}})
    )
    tag = uuid.uuid4().hex[:8]
    channels = {c: f"bringup-{tag}-{c}" for c in ("can0", "can1")}
    driver = CanDriver(robot, config=load_can_config(robot, buses_yaml), channel_map=channels)
    buses = emulate_driver_buses(driver)
    flags = ["--buses", str(buses_yaml)]
    for name, device in channels.items():
        flags += ["--channel", f"{name}={device}"]
    yield buses, flags
    for bus in buses.values():
        bus.stop()


def test_can_scan_finds_motors_on_both_channels_a_missing_one_and_an_unknown_id(
    robot, can_rig, capsys
):
    from hal.drivers.mit_protocol import MOTOR_MODELS
    from hal.emulators.can_motor import EmulatedMotor

    buses, flags = can_rig
    del buses["can0"].motors[knee(robot)]
    buses["can1"].motors[UNKNOWN_ID] = EmulatedMotor(UNKNOWN_ID, MOTOR_MODELS["AK80-6_V2"])
    for bus in buses.values():
        bus.start()
    code = main(["scan", "--driver", "can", *flags, "--ids", "1-100", "--wait", "0.3", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 1
    assert result["missing"] == ["LF_knee"]
    assert result["unexpected"] == [UNKNOWN_ID]
    rows = {r["id"]: r for r in result["found"]}
    assert rows[1]["joint"] == "spine_1" and rows[1]["bus"] == "can0"
    assert rows[43]["joint"] == "RH_knee" and rows[43]["bus"] == "can1"
    assert rows[1]["model_number"] is None  # MIT mode carries no model number


def test_scan_ids_flag_refuses_a_bad_range(capsys):
    with pytest.raises(SystemExit) as info:
        main(["scan", "--driver", "can", "--ids", "0-5000"])
    assert info.value.code == 2
    assert "ids must be in 1..2047" in capsys.readouterr().err


# --- jog -------------------------------------------------------------------------------------
def test_jog_moves_one_joint_with_torque_on_for_it_only_then_releases(robot, full_chain):
    servo = full_chain.servos[knee(robot)]
    torqued: set[int] = set()
    original = servo.step

    def spy(dt: float) -> None:
        torqued.update(i for i, s in full_chain.servos.items() if s.torque_on)
        original(dt)

    servo.step = spy  # type: ignore[method-assign]
    proc_code = main(
        ["jog", "LF_knee", "--to", "0.5", "--driver", "dynamixel", "--port", full_chain.port]
    )
    assert proc_code == 0
    assert torqued == {knee(robot)}
    assert dx.ticks_to_rad(dx.signed32(servo.get_int(dx.PRESENT_POSITION))) == pytest.approx(
        0.5, abs=0.02
    )
    assert torque_off_everywhere(full_chain)


def test_jog_by_is_relative_and_holds_when_asked(robot, full_chain, capsys):
    yaw = full_chain.servos[robot.servo_ids[robot.index("LF_yaw")]]
    yaw.set_int(dx.PRESENT_POSITION, dx.rad_to_ticks(0.1))
    code = main(
        [
            "jog",
            "LF_yaw",
            "--by",
            "-0.3",
            "--then",
            "hold",
            "--hold-seconds",
            "0.2",
            "--driver",
            "dynamixel",
            "--port",
            full_chain.port,
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    start = float(out.split(":")[1].split("->")[0])
    assert start == pytest.approx(0.1, abs=2e-3)
    assert dx.ticks_to_rad(dx.signed32(yaw.get_int(dx.PRESENT_POSITION))) == pytest.approx(
        -0.2, abs=0.02
    )


def test_jog_refuses_a_goal_outside_the_limits_naming_them(full_chain, capsys):
    code = main(
        ["jog", "LF_knee", "--by", "-0.5", "--driver", "dynamixel", "--port", full_chain.port]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "LF_knee" in err and "[0, 2.3]" in err
    assert torque_off_everywhere(full_chain)


def test_jog_with_a_missing_servo_names_it(chain_without_knee, capsys):
    code = main(
        ["jog", "LF_yaw", "--by", "0.1", "--driver", "dynamixel", "--port", chain_without_knee.port]
    )
    assert code == 2
    assert "LF_knee" in capsys.readouterr().err


def test_jog_on_can_moves_the_motor(robot, can_rig, capsys):
    buses, flags = can_rig
    for bus in buses.values():
        bus.start()
    code = main(["jog", "RH_yaw", "--to", "0.3", "--driver", "can", *flags])
    assert code == 0, capsys.readouterr().err
    motor = buses["can1"].motors[robot.servo_ids[robot.index("RH_yaw")]]
    assert motor.position == pytest.approx(0.3, abs=0.02)
    assert not any(m.motor_mode for b in buses.values() for m in b.motors.values())


def test_jog_unknown_joint_lists_the_joints(full_chain, capsys):
    code = main(["jog", "tail", "--by", "0.1", "--driver", "dynamixel", "--port", full_chain.port])
    assert code == 2
    assert "unknown joint 'tail'" in capsys.readouterr().err


# --- doctor ----------------------------------------------------------------------------------
def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def doctor_json(capsys, *args: str) -> tuple[int, dict[str, dict]]:
    listen = f"tcp/127.0.0.1:{free_port()}"
    code = main(["doctor", "--json", "--timeout", "0.2", "--zenoh-listen", listen, *args])
    checks = json.loads(capsys.readouterr().out)
    return code, {c["name"]: c for c in checks}


def test_doctor_on_a_healthy_dynamixel_chain_passes(full_chain, capsys):
    code, checks = doctor_json(capsys, "--driver", "dynamixel", "--port", full_chain.port)
    assert code == 0, checks
    assert checks["robot description"]["status"] == "ok"
    assert checks[f"permissions of {full_chain.port}"]["status"] == "ok"
    assert checks[f"latency timer of {full_chain.port}"]["status"] == "n/a"
    assert checks["servos on the bus"]["status"] == "ok"
    assert checks["clock offset to the robot"]["status"] == "warn"  # no onboard is running


def test_doctor_names_a_missing_servo_and_fails(chain_without_knee, capsys):
    code, checks = doctor_json(capsys, "--driver", "dynamixel", "--port", chain_without_knee.port)
    assert code == 1
    servos = checks["servos on the bus"]
    assert servos["status"] == "fail" and "LF_knee" in servos["detail"]
    assert "servo_id" in servos["fix"]


def test_doctor_warns_about_an_unknown_id(robot, capsys):
    with EmulatedDynamixelChain((*robot.servo_ids, UNKNOWN_ID)) as emu:
        code, checks = doctor_json(capsys, "--driver", "dynamixel", "--port", emu.port)
    assert code == 0
    assert checks["servos on the bus"]["status"] == "warn"
    assert str(UNKNOWN_ID) in checks["servos on the bus"]["detail"]


def knee_out_of_range(tmp_path: Path) -> tuple[Path, Path]:
    """(robot.yaml, calibration) whose LF_knee maps past the servo's last tick.

    The schema allows offsets up to 0.6 rad; with the shipped knee limit of 2.3 rad that is tick
    3938, still inside. A robot whose knee reaches 3.0 rad puts it at 3.6 rad = tick 4394.8.
    """
    cal = yaml.safe_load((REPO / "calibration/robots/salamander.yaml").read_text())
    cal["joints"]["joints"]["LF_knee"] = {"offset_rad": 0.6, "direction": 1}
    cal_path = tmp_path / "cal.yaml"
    cal_path.write_text(yaml.safe_dump(cal))
    robot_yaml = yaml.safe_load((REPO / "hal/description/salamander/robot.yaml").read_text())
    for j in robot_yaml["joints"]:
        if j["name"] == "LF_knee":
            j["upper"] = 3.0
    desc = tmp_path / "robot"
    desc.mkdir()
    for f in (REPO / "hal/description/salamander").iterdir():
        if f.name != "robot.yaml":
            (desc / f.name).symlink_to(f)
    (desc / "robot.yaml").write_text(yaml.safe_dump(robot_yaml))
    return desc / "robot.yaml", cal_path


def test_doctor_refuses_a_calibration_outside_the_servo_range(full_chain, tmp_path, capsys):
    robot_yaml, cal = knee_out_of_range(tmp_path)
    code, checks = doctor_json(
        capsys,
        *("--driver", "dynamixel", "--port", full_chain.port),
        *("--robot", str(robot_yaml), "--calibration", str(cal)),
    )
    assert code == 1
    check = checks["dynamixel config and servo ranges"]
    assert check["status"] == "fail"
    assert "LF_knee" in check["detail"] and "4394.8" in check["detail"]


def test_onboard_refuses_a_calibration_outside_the_servo_range_at_load(tmp_path):
    robot_yaml, cal = knee_out_of_range(tmp_path)
    proc = salamander(
        *("onboard", "--driver", "dynamixel"),
        *("--robot", str(robot_yaml), "--calibration", str(cal)),
    )
    assert proc.returncode == 2
    assert "LF_knee" in proc.stderr and "4394.8" in proc.stderr and "0..4095" in proc.stderr


def test_doctor_reports_can_links_through_ip(can_rig, capsys):
    _, flags = can_rig
    code, checks = doctor_json(capsys, "--driver", "can", "--interface", "socketcan", *flags)
    assert code == 1  # this machine has no SocketCAN
    link = next(c for n, c in checks.items() if n.startswith("CAN link bringup-"))
    assert link["status"] in ("fail", "warn") and link["fix"]


def test_doctor_checks_that_connect_endpoints_answer(capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, checks = doctor_json(capsys, "--zenoh-connect", f"tcp/127.0.0.1:{port}")
    check = checks[f"zenoh connect tcp/127.0.0.1:{port}"]
    assert code == 1 and check["status"] == "fail" and "start the peer" in check["fix"]


def test_doctor_warns_when_no_onboard_answers_the_clock_exchange(capsys):
    _, checks = doctor_json(capsys)
    check = checks["clock offset to the robot"]
    assert check["status"] == "warn" and "no clock exchange with robot" in check["detail"]
    assert "start salamander onboard" in check["fix"]


def test_doctor_measures_the_clock_offset_to_a_running_onboard(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    onboard = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "salamander",
            "onboard",
            "--driver",
            "mujoco",
            "--zenoh-listen",
            endpoint,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    try:
        assert "onboard ready" in onboard.stdout.readline()
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "salamander",
                "doctor",
                "--json",
                "--timeout",
                "3",
                "--zenoh-connect",
                endpoint,
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
        )
    finally:
        onboard.send_signal(signal.SIGINT)
        onboard.wait(timeout=30)
    check = {c["name"]: c for c in json.loads(out.stdout)}["clock offset to the robot"]
    # One host, one clock: the estimate is ok and within its own small uncertainty of zero.
    assert check["status"] == "ok", check
    assert "robot clock" in check["detail"] and "round trip" in check["detail"]


def test_doctor_checks_the_bus_the_onboard_config_names(full_chain, tmp_path, capsys):
    config = yaml.safe_load((REPO / "onboard" / "onboard.yaml").read_text())
    config["driver"] = {"name": "dynamixel", "kwargs": {"port": full_chain.port}}
    path = tmp_path / "onboard.yaml"
    path.write_text(yaml.safe_dump(config))
    code, checks = doctor_json(capsys, "--config", str(path))
    assert code == 0, checks
    assert checks[f"permissions of {full_chain.port}"]["status"] == "ok"
    assert checks["servos on the bus"]["status"] == "ok"


def test_onboard_on_a_bus_reports_each_bus_when_it_stops(full_chain, tmp_path, capsys):
    config = yaml.safe_load((REPO / "onboard" / "onboard.yaml").read_text())
    config["driver"] = {"name": "dynamixel", "kwargs": {"port": full_chain.port}}
    config["link"]["listen"] = [f"tcp/127.0.0.1:{free_port()}"]
    path = tmp_path / "onboard.yaml"
    path.write_text(yaml.safe_dump(config))
    assert main(["onboard", "--config", str(path), "--seconds", "0.3"]) == 0
    err = capsys.readouterr().err
    assert "onboard stopped: torque off, dynamixel driver closed" in err
    line = next(x for x in err.splitlines() if x.startswith(f"bus {full_chain.port}:"))
    assert "timeouts 0" in line and "last error: none" in line
    assert torque_off_everywhere(full_chain)
