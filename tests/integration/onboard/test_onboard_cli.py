"""`salamander onboard` as a real process, with `monitor`, `teleop` and `estop` talking to it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator

import pytest

from tests.cli import REPO, cli_env, salamander
from tests.integration.onboard.conftest import free_port, wait_until

START_TIMEOUT_S = 60.0  # a cold start imports MuJoCo and zenoh; generous for a loaded machine


class Onboard:
    """A `salamander onboard` child process; ``ready`` is set on its "onboard ready" line."""

    def __init__(self, argv: list[str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "salamander", "onboard", *argv],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=cli_env(),
        )
        self.ready = threading.Event()
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self._threads = [
            threading.Thread(target=self._pump, args=(self.proc.stdout, self.stdout), daemon=True),
            threading.Thread(target=self._pump, args=(self.proc.stderr, self.stderr), daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _pump(self, stream, lines: list[str]) -> None:
        for line in stream:
            lines.append(line)
            if line.strip() == "onboard ready":
                self.ready.set()

    def stop(self) -> int:
        """SIGTERM, wait, return the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        for t in self._threads:
            t.join(timeout=5)
        return rc


@pytest.fixture(scope="module")
def onboard() -> Iterator[tuple[Onboard, str]]:
    """One onboard (MuJoCo, real time) on a free loopback port for the module's tests."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    ob = Onboard(["--driver", "mujoco", "--robot-id", "clitest", "--zenoh-listen", ep])
    if not ob.ready.wait(START_TIMEOUT_S):
        ob.stop()
        pytest.fail(f"onboard did not get ready:\n{''.join(ob.stderr)}")
    yield ob, ep
    assert ob.stop() == 0, "".join(ob.stderr)


def client(ep: str) -> list[str]:
    return ["--robot-id", "clitest", "--zenoh-connect", ep]


def test_monitor_json_prints_one_state_object_per_line(onboard) -> None:
    _ob, ep = onboard
    out = salamander("monitor", "--json", "--count", "5", *client(ep))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 5
    for line in lines:
        d = json.loads(line)
        assert {"mode", "cmd_seq", "cmd_age_s", "t", "measured", "rejections"} <= d.keys()
        assert d["driver"] == "mujoco" and len(d["measured"]) == 19


def test_teleop_script_makes_it_walk(onboard) -> None:
    _ob, ep = onboard
    out = salamander("teleop", "--script", "g,w*5,.*15", *client(ep))
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["sent"] == 21
    assert "WALK" in summary["modes_seen"]


def test_estop_latches_and_reset_releases(onboard) -> None:
    _ob, ep = onboard
    stop = salamander("estop", *client(ep))
    assert stop.returncode == 0, stop.stderr
    assert "ESTOP" in stop.stdout
    state = json.loads(salamander("monitor", "--json", "--count", "1", *client(ep)).stdout)
    assert state["mode"] == "ESTOP"
    reset = salamander("estop", "--reset", *client(ep))
    assert reset.returncode == 0, reset.stderr
    assert "STAND" in reset.stdout


def test_arm_is_refused_during_an_estop_and_confirmed_after_the_reset(onboard) -> None:
    _ob, ep = onboard
    assert salamander("estop", *client(ep)).returncode == 0
    refused = salamander("arm", "--timeout", "0.5", *client(ep))
    assert refused.returncode == 1
    assert "reset an e-stop or a fault first" in refused.stderr
    reset = salamander("estop", "--reset", *client(ep))
    assert "disarmed" in reset.stdout
    armed = salamander("arm", *client(ep))
    assert armed.returncode == 0, armed.stderr
    assert "arm confirmed: mode STAND (armed)" in armed.stdout


def test_monitor_without_an_onboard_says_so_and_fails() -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    out = salamander("monitor", "--seconds", "1", *client(ep))
    assert out.returncode == 1
    assert "no state" in out.stderr


def test_bad_config_file_exits_2_naming_file_key_and_range(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("loop:\n  rate_hz: 5000\n")
    out = salamander("onboard", "--config", str(bad))
    assert out.returncode == 2
    assert (
        str(bad) in out.stderr and "loop.rate_hz" in out.stderr and "[10.0, 1000.0]" in out.stderr
    )


def test_missing_config_file_exits_2(tmp_path) -> None:
    out = salamander("onboard", "--config", str(tmp_path / "absent.yaml"))
    assert out.returncode == 2
    assert "absent.yaml" in out.stderr and "file not found" in out.stderr


def test_bad_flags_exit_2_with_the_allowed_values() -> None:
    out = salamander("onboard", "--driver", "ethercat")
    assert out.returncode == 2 and "invalid choice" in out.stderr and "mujoco" in out.stderr
    out = salamander("onboard", "--seconds", "-1")
    assert out.returncode == 2 and "--seconds" in out.stderr and "out of range" in out.stderr
    out = salamander("onboard", "--zenoh-listen", "nonsense")
    assert (
        out.returncode == 2
        and "--zenoh-listen" in out.stderr
        and "tcp/127.0.0.1:7447" in out.stderr
    )
    out = salamander("onboard", "--driver", "can", "--lockstep")
    assert out.returncode == 2 and "lockstep is for mujoco" in out.stderr


def test_driver_fault_at_startup_exits_3(tmp_path) -> None:
    port = f"tcp/127.0.0.1:{free_port()}"
    cfg = tmp_path / "dxl.yaml"
    cfg.write_text(f"driver: {{name: dynamixel, kwargs: {{port: {tmp_path}/no-such-tty}}}}\n")
    out = salamander("onboard", "--config", str(cfg), "--zenoh-listen", port)
    assert out.returncode == 3, out.stderr
    assert "driver fault at start-up" in out.stderr


def test_lockstep_seconds_runs_and_exits_0() -> None:
    port = f"tcp/127.0.0.1:{free_port()}"
    out = salamander("onboard", "--lockstep", "--seconds", "0.5", "--zenoh-listen", port)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "onboard ready"


def test_the_simulated_robot_publishes_its_trunk_pose_as_a_mocap_stream(onboard) -> None:
    from wire.link import Link, LinkConfig
    from wire.protocol import MocapPose, decode, mocap_key

    _ob, ep = onboard
    poses: list[MocapPose] = []
    with Link(LinkConfig(connect=[ep])) as link:
        link.subscribe(
            mocap_key("clitest", "trunk"), lambda _k, p: poses.append(decode(p, MocapPose))
        )
        assert wait_until(lambda: len(poses) >= 5)
    assert poses[-1].body == "trunk" and poses[-1].tracked
    assert 0.05 < poses[-1].position[2] < 0.2  # the standing trunk's height


def test_a_bad_sim_mocap_section_exits_2_naming_the_key(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim_mocap:\n  rate_hz: 0\n")
    out = salamander("onboard", "--config", str(bad))
    assert out.returncode == 2
    assert str(bad) in out.stderr and "sim_mocap.rate_hz" in out.stderr
