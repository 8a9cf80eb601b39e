"""`salamander demo`: the onboard and the offboard as two child processes over zenoh on loopback.

Starts `salamander onboard --driver mujoco` (real time) listening on a free 127.0.0.1 port, waits
for its "onboard ready" line, starts `salamander offboard --arm` connected to it (the demo is the
operator, so it arms the robot once at start), waits for the path to complete, stops both (SIGINT, then SIGKILL after a timeout) and prints the metrics of `salamander
eval` plus the onboard's rejection and clamp counters and each process's CPU share.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import ctypes
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from salamander.common import add_path_controller_args, add_robot_args, bounded_float

READY_LINE = "onboard ready"
PR_SET_PDEATHSIG = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `salamander demo`."""
    add_path_controller_args(parser, path="sine", controller="sac-ic")
    parser.add_argument(
        "--config",
        default=None,
        help="planner config YAML (default: offboard/planner.yaml); its sim_mocap "
        "section configures the onboard's mocap mock, as in `salamander eval`",
    )
    parser.add_argument(
        "--onboard-config",
        default=None,
        help="onboard config YAML to start from (default: onboard/onboard.yaml)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the mocap noise (default 0)")
    parser.add_argument(
        "--seconds-max",
        type=bounded_float("--seconds-max", 0.0, 36000.0, lo_open=True),
        default=None,
        help="give up after this many seconds of walking (default: config)",
    )
    parser.add_argument(
        "--ready-timeout",
        type=bounded_float("--ready-timeout", 0.0, 600.0, lo_open=True),
        default=60.0,
        help="seconds to wait for 'onboard ready' (default 60)",
    )
    add_robot_args(parser)
    parser.add_argument(
        "--log", default=None, metavar="DIR", help="both processes record MCAP logs into DIR"
    )
    parser.add_argument(
        "--plot", default=None, metavar="FILE.png", help="draw the target path and the trajectory"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--robots",
        type=int,
        default=1,
        metavar="N",
        help="run N simulated robots (ids <id>-1 ... <id>-N) and their planners through one "
        "zenoh router; prints the metrics per robot (default 1: onboard and offboard directly)",
    )
    parser.add_argument(
        "--secure",
        default=None,
        metavar="DIR",
        help="every process over mutual TLS with its role's identity from DIR, through one "
        "router; a new or empty DIR gets the keys (salamander keys init). docs/security.md",
    )


# child processes -----------------------------------------------------------------------------
def _die_with_parent() -> None:
    """In the child: get SIGTERM when the parent dies, so a killed demo leaves no orphan."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    """A `salamander` subcommand in its own process group, with stdout lines and a stderr tail."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> None:
        self.name = name
        self.argv = [sys.executable, "-m", "salamander", *argv]
        self._err = tempfile.TemporaryFile()  # noqa: SIM115 - closed in stop()
        self.lines: collections.deque[str] = collections.deque(maxlen=10000)
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(
            self.argv,
            stdout=subprocess.PIPE,
            stderr=self._err,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent,
            env=env,
            text=True,
        )
        self._reader = threading.Thread(target=self._read, name=f"{name}-stdout", daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        """Process id (also the process-group id)."""
        return self.proc.pid

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_for_line(self, text: str, timeout: float) -> bool:
        """True once a stdout line contains ``text``; False on timeout or if the child exits."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if any(text in line for line in self.lines):
                    return True
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._reader.is_alive()):
                    return False
                self._cond.wait(min(left, 0.1))

    def stdout_text(self) -> str:
        """Everything printed so far (after the child exits: all of it)."""
        if self.proc.poll() is not None:
            self._reader.join(timeout=5.0)
        with self._cond:
            return "\n".join(self.lines)

    def stderr_tail(self, n: int = 20) -> str:
        """The last ``n`` lines the child wrote to stderr."""
        self._err.seek(0)
        text = self._err.read().decode(errors="replace")
        return "\n".join(text.splitlines()[-n:])

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the child's process group (no-op once it is gone)."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, sig)

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGINT, wait ``timeout``, then SIGKILL; reaps the child and returns its exit status."""
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout)
        # Kill the whole group even if the leader exited: nothing of it may outlive the demo.
        self.signal(signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(5.0)
        self._reader.join(timeout=5.0)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self._err.close()
        return self.proc.returncode


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time (s) of ``pid`` from /proc/<pid>/stat; None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def onboard_config_file(base: str | None, sim_mocap: Any, seed: int, directory: Path) -> Path:
    """An onboard config: ``base`` (default onboard.yaml) with the planner's sim_mocap and seed."""
    import dataclasses

    import yaml

    from hal.config import read_yaml
    from onboard.config import DEFAULT_CONFIG, load_onboard_config

    data = read_yaml(base if base is not None else DEFAULT_CONFIG)
    mock = dict(data.get("sim_mocap") or {})
    mock.update(dataclasses.asdict(sim_mocap))
    mock["seed"] = seed
    data["sim_mocap"] = mock
    out = directory / "onboard.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    load_onboard_config(out)  # a bad base file fails here, naming the key, not in the child
    return out


class DemoError(RuntimeError):
    """A child process failed; the message includes its stderr tail."""


def _fail(child: Child, what: str) -> DemoError:
    return DemoError(
        f"{child.name} {what} (exit status {child.proc.poll()}); last lines of its stderr:\n"
        f"{child.stderr_tail()}"
    )


def run_demo(args: argparse.Namespace) -> dict[str, Any]:
    """Run both processes to the end of the path; the summary dict (raises DemoError)."""
    from hal.errors import ConfigError
    from hal.robot import load_robot
    from offboard.controllers import UnknownControllerError, controller_class
    from offboard.paths import make_path
    from offboard.service_config import load_service_config

    # Bad config, path or controller: exit 2 here, before any child starts.
    cfg = load_service_config(args.config)
    robot = load_robot(args.robot)
    hl = cfg.planner.highlevel
    make_path(args.path, hl.path.spacing, hl.path)
    try:
        controller_class(args.controller)
    except UnknownControllerError as exc:
        raise ConfigError("--controller", "", str(exc)) from None
    if args.log:
        from onboard.telemetry import LogError, check_log_dir

        try:
            check_log_dir(args.log)
        except LogError as exc:
            raise ConfigError("--log", "", str(exc)) from None
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    robot_id = robot.robot_id
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    children: list[Child] = []
    with tempfile.TemporaryDirectory(prefix="salamander-demo-") as tmp:
        tmpdir = Path(tmp)
        onboard_cfg = onboard_config_file(
            args.onboard_config, cfg.planner.sim_mocap, args.seed, tmpdir
        )
        trajectory = tmpdir / "trajectory.csv"
        log = ["--log", args.log] if args.log else []
        try:
            onboard = Child(
                "onboard",
                [
                    "onboard",
                    "--driver",
                    "mujoco",
                    "--config",
                    str(onboard_cfg),
                    "--robot",
                    args.robot,
                    "--robot-id",
                    robot_id,
                    "--zenoh-listen",
                    endpoint,
                    *log,
                ],
                env,
            )
            children.append(onboard)
            if not onboard.wait_for_line(READY_LINE, args.ready_timeout):
                raise _fail(onboard, f"did not print {READY_LINE!r} within {args.ready_timeout} s")
            off_argv = [
                "offboard",
                "--path",
                args.path,
                "--controller",
                args.controller,
                "--robot",
                args.robot,
                "--robot-id",
                robot_id,
                "--zenoh-connect",
                endpoint,
                "--json",
                "--arm",  # the demo is the operator: it arms the robot, once, at start
                "--trajectory",
                str(trajectory),
                *log,
            ]
            if args.config:
                off_argv += ["--config", args.config]
            if args.seconds_max is not None:
                off_argv += ["--seconds-max", str(args.seconds_max)]
            cpu0 = {c.name: (cpu_seconds(c.pid), time.monotonic()) for c in (onboard,)}
            offboard = Child("offboard", off_argv, env)
            children.append(offboard)
            cpu0["offboard"] = (cpu_seconds(offboard.pid), time.monotonic())
            cpu1: dict[str, tuple[float | None, float]] = {}
            while offboard.proc.poll() is None:
                if onboard.proc.poll() is not None:
                    raise _fail(onboard, "exited while the offboard was running")
                for c in children:  # the last reading before the offboard exits
                    cpu1[c.name] = (cpu_seconds(c.pid), time.monotonic())
                time.sleep(0.2)
            status = offboard.proc.returncode
            lines = [ln for ln in offboard.stdout_text().splitlines() if ln.startswith("{")]
            if status not in (0, 1) or not lines:
                raise _fail(offboard, "ended without printing its metrics")
            result = json.loads(lines[-1])
            if onboard.proc.poll() is not None:
                raise _fail(onboard, "exited before the end of the run")
        finally:
            for c in reversed(children):
                c.stop()
        result["cpu_share"] = {
            name: _share(cpu0.get(name), cpu1.get(name)) for name in ("onboard", "offboard")
        }
        if args.plot:
            _plot(cfg, args.path, trajectory, result, args.plot)
    result.update(
        {"path": args.path, "controller": args.controller, "seed": args.seed, "endpoint": endpoint}
    )
    return result


def _share(
    a: tuple[float | None, float] | None, b: tuple[float | None, float] | None
) -> float | None:
    """CPU seconds per wall second between two readings (1.0 = one core busy)."""
    if a is None or b is None or a[0] is None or b[0] is None or b[1] <= a[1]:
        return None
    return (b[0] - a[0]) / (b[1] - a[1])


def _plot(cfg: Any, path_spec: str, trajectory: Path, result: dict[str, Any], out: str) -> None:
    import numpy as np

    from offboard.evaluation import EpisodeResult, plot_runs
    from offboard.metrics import TrackingMetrics
    from offboard.paths import make_path

    hl = cfg.planner.highlevel
    path = make_path(path_spec, hl.path.spacing, hl.path)
    xy = (
        np.loadtxt(trajectory, delimiter=",", skiprows=1, ndmin=2)
        if trajectory.exists()
        else np.zeros((0, 2))
    )
    fields = TrackingMetrics.__dataclass_fields__
    metrics = TrackingMetrics(**{k: result[k] for k in fields})
    run = EpisodeResult(metrics, path, xy.reshape(-1, 2), np.zeros((0, 3)), result["wall_s"])
    plot_runs([(result.get("controller", "demo"), run)], out, f"demo on {path_spec}")


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the summary."""
    if args.robots != 1 or args.secure is not None:
        return _run_fleet(args)
    try:
        out = run_demo(args)
    except DemoError as exc:
        print(f"salamander demo: error: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:22s} {v}")
    return 0 if out.get("completed") else 1


def _run_fleet(args: argparse.Namespace) -> int:
    from salamander.commands.demo_fleet import print_fleet, run_fleet
    from salamander.common import UsageError

    if not 1 <= args.robots <= 8:
        raise UsageError(
            f"--robots {args.robots}: use 1..8 (each simulated robot needs ~0.15 core)"
        )
    try:
        out = run_fleet(args)
    except DemoError as exc:
        print(f"salamander demo: error: {exc}", file=sys.stderr)
        return 1
    print_fleet(out, args.json)
    return 0 if out["completed"] else 1
