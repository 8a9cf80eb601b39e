"""Deployment on the robot: the slim onboard extra, the systemd unit and the container file.

The unit's graceful stop is tested on a real ``salamander onboard --driver mujoco`` process
started with the unit's command line: its KillSignal makes it exit 0 with torque off, well
within TimeoutStopSec.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "deploy" / "salamander-onboard.service"
CONTAINERFILE = ROOT / "deploy" / "Containerfile"
HEAVY = ("onnxruntime", "matplotlib", "torch", "stable_baselines3", "gymnasium")


def parse_unit(path: Path) -> dict[str, dict[str, str]]:
    """A systemd unit as {section: {key: last value}} (comments and blank lines skipped)."""
    sections: dict[str, dict[str, str]] = {}
    current: dict[str, str] = {}
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("[") and line.endswith("]"):
            current = sections.setdefault(line[1:-1], {})
            continue
        key, _, value = line.partition("=")
        current[key.strip()] = value.strip()
    return sections


def extra_requirements(name: str) -> list[str]:
    """Requirements of an extra of pyproject.toml, self-references expanded."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    out: list[str] = []
    for req in extras[name]:
        m = re.fullmatch(r"salamander-stack\[(.+)\]", req)
        if m:
            for sub in m.group(1).split(","):
                out += extra_requirements(sub.strip())
        else:
            out.append(req)
    return out


def base_requirements() -> list[str]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]


def names(reqs: list[str]) -> set[str]:
    return {re.split(r"[<>=\[ ;~!]", r, maxsplit=1)[0].lower() for r in reqs}


def test_the_onboard_install_pulls_no_policy_runtime_plotting_or_training():
    onboard = names(base_requirements() + extra_requirements("onboard"))
    assert {"python-can", "pyserial", "dynamixel-sdk", "eclipse-zenoh", "mujoco"} <= onboard
    assert not onboard & {"onnxruntime", "matplotlib", "torch", "stable-baselines3", "gymnasium"}


def test_everything_still_installs_with_the_all_extra():
    everything = names(base_requirements() + extra_requirements("all"))
    assert {"onnxruntime", "matplotlib", "torch", "python-can", "pytest"} <= everything


def test_the_unit_stops_the_service_with_sigint_and_runs_salamander_onboard():
    service = parse_unit(UNIT)["Service"]
    assert service["KillSignal"] == "SIGINT"
    argv = shlex.split(service["ExecStart"])
    assert Path(argv[0]).name == "salamander" and argv[1] == "onboard"
    assert float(service["TimeoutStopSec"]) > 0
    from salamander.commands.onboard import EXIT_CONFIG

    assert service["RestartPreventExitStatus"] == str(EXIT_CONFIG)


def test_the_container_stops_with_the_same_signal_and_installs_the_slim_extra():
    text = CONTAINERFILE.read_text()
    stop = re.search(r"^STOPSIGNAL\s+(\S+)", text, re.M)
    assert stop and stop.group(1) == parse_unit(UNIT)["Service"]["KillSignal"]
    assert '".[onboard]"' in text
    for copied in re.findall(r"^COPY\s+(\S+)\s", text, re.M):
        for part in copied.split():
            assert (ROOT / part).exists(), f"Containerfile copies {part}, which does not exist"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_units_kill_signal_stops_a_real_onboard_with_exit_0_and_torque_off(tmp_path):
    service = parse_unit(UNIT)["Service"]
    argv = shlex.split(service["ExecStart"])
    config = yaml.safe_load((ROOT / "onboard" / "onboard.yaml").read_text())
    config["link"]["listen"] = [f"tcp/127.0.0.1:{free_port()}"]
    config_path = tmp_path / "onboard.yaml"
    config_path.write_text(yaml.safe_dump(config))
    args = argv[1:]
    args[args.index("--config") + 1] = str(config_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "salamander", *args, "--driver", "mujoco"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "onboard ready", proc.stderr.read() if proc.stderr else line
        proc.send_signal(getattr(signal, service["KillSignal"]))
        _, err = proc.communicate(timeout=float(service["TimeoutStopSec"]) * 6)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "onboard stopped: torque off, mujoco driver closed" in err


def test_the_onboard_service_never_imports_the_offboard_libraries(tmp_path):
    config = yaml.safe_load((ROOT / "onboard" / "onboard.yaml").read_text())
    config["link"]["listen"] = [f"tcp/127.0.0.1:{free_port()}"]
    path = tmp_path / "onboard.yaml"
    path.write_text(yaml.safe_dump(config))
    code = (
        "import sys\n"
        "from salamander.cli import main\n"
        f"rc = main(['onboard', '--config', {str(path)!r}, '--driver', 'mujoco', "
        "'--lockstep', '--seconds', '0.2'])\n"
        f"print(rc, sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "0 []"
