"""Stop latencies and the cost of an oversized message, against a real `salamander onboard`.

Starts `salamander onboard --driver mujoco` (real time) as a child process on a free loopback
port and measures, over ``--trials`` trials each, with monotonic clocks in this process:

- ``estop``: an ESTOP request published -> the first State in ESTOP received (the robot walking
  before each trial; reset and armed again after it);
- ``watchdog``: the last walking command published -> the first State in SAFE_STOP received;
  ``beyond_timeout`` is that minus ``cmd_timeout`` (what the watchdog adds to its own timeout);
- ``oversized``: the loop's worst period (State ``period_max_s``, over a 1 s window) in the 1 s
  after a message of 100 bytes and after one of 100 MB on the command key, each sent by a
  separate process with zenoh's default configuration, and the onboard's resident memory growth
  (/proc) over all the 100 MB trials.

Run: ``python benchmarks/bench_safety.py [--trials 20]``. Prints JSON and merges it into
``benchmarks/results.json`` under ``safety``. The machine may be shared: the load average is
stored with the figures.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks.common import merge

ROBOT_ID = "bench"
COMMAND_PERIOD_S = 0.05
STATS_WINDOW = 200  # loop periods (1 s at 200 Hz): each oversized trial sees only its own second
ATTACKER = """
import sys, time, zenoh
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", '["' + sys.argv[1] + '"]')
conf.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(conf)
time.sleep(0.5)
pub = s.declare_publisher(sys.argv[2], congestion_control=zenoh.CongestionControl.BLOCK)
print("ready", flush=True)
sys.stdin.readline()
pub.put(bytes(int(sys.argv[3])))
print("sent", flush=True)
time.sleep(0.5)
s.close()
"""


def _ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values) * 1e3
    return {
        "p50_ms": round(float(np.median(a)), 2),
        "p99_ms": round(float(np.percentile(a, 99)), 2),
        "max_ms": round(float(a.max()), 2),
        "n": int(a.size),
    }


class Bench:
    """The onboard child, this process's zenoh session and a 20 Hz walking commander."""

    def __init__(self, tmp: Path) -> None:
        from onboard.config import load_onboard_config
        from salamander.commands.onboard import READY_LINE
        from simulation.processes import Child, free_port
        from wire.link import Link, LinkConfig
        from wire.protocol import Sender, State, decode, state_key

        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        cfg_path = tmp / "onboard.yaml"
        cfg_path.write_text(yaml.safe_dump({"loop": {"stats_window": STATS_WINDOW}}))
        cfg = load_onboard_config(cfg_path)
        self.cmd_timeout = cfg.modes.cmd_timeout
        self.period_ms = 1e3 * cfg.period
        argv = ["onboard", "--driver", "mujoco", "--config", str(cfg_path)]
        argv += ["--robot-id", ROBOT_ID, "--zenoh-listen", self.endpoint]
        self.child = Child("onboard", argv)
        if not self.child.wait_for_line(READY_LINE, 60.0):
            raise RuntimeError(f"onboard did not start:\n{self.child.stderr_tail()}")
        self.link = Link(LinkConfig(connect=[self.endpoint]))
        self.sender = Sender()
        self.lock = threading.Lock()
        self.states: list[tuple[float, Any]] = []
        self.walking = threading.Event()
        self.last_cmd_t = 0.0
        self._stop = threading.Event()

        def on_state(_key: str, payload: bytes) -> None:
            rx = time.monotonic()
            msg = decode(payload, State)
            with self.lock:
                self.states.append((rx, msg))

        self.link.subscribe(state_key(ROBOT_ID), on_state)
        self._commander = threading.Thread(target=self._command, daemon=True)
        self._commander.start()

    def _command(self) -> None:
        from wire.protocol import Command, Heartbeat, Role, cmd_key, heartbeat_key

        cmd = self.link.publisher(cmd_key(ROBOT_ID), urgent=True)
        hb = self.link.publisher(heartbeat_key(ROBOT_ID, "offboard"), urgent=True)
        while not self._stop.wait(COMMAND_PERIOD_S):
            if self.walking.is_set():
                cmd(self.sender.seal(Command(0.04, 0.04, 0.0), time.time_ns()))
                self.last_cmd_t = time.monotonic()
            hb(self.sender.seal(Heartbeat(Role.OFFBOARD, 1.0), time.time_ns()))

    def request(self, action_name: str) -> float:
        """Publish an EStop request; the monotonic time it was sent."""
        from wire.protocol import EStop, EStopAction, estop_key

        pub = self.link.publisher(estop_key(ROBOT_ID), urgent=True, must_arrive=True)
        data = self.sender.seal(EStop(EStopAction[action_name]), time.time_ns())
        t = time.monotonic()
        pub(data)
        return t

    def wait_mode(self, mode_name: str, since: float, timeout: float = 10.0) -> float:
        """Receive time of the first State in ``mode_name`` after ``since``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                for rx, s in self.states:
                    if rx >= since and s.mode.name == mode_name:
                        return rx
            time.sleep(0.0005)
        raise RuntimeError(f"no {mode_name} state within {timeout} s")

    def walk(self) -> None:
        """Arm and command walking until a WALK state arrives."""
        self.walking.set()
        t = self.request("ARM")
        self.wait_mode("WALK", t)

    def states_between(self, t0: float, t1: float) -> list[Any]:
        with self.lock:
            return [s for rx, s in self.states if t0 <= rx <= t1]

    def rss_kb(self) -> int:
        with open(f"/proc/{self.child.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        raise RuntimeError("no VmRSS")

    def close(self) -> None:
        self._stop.set()
        self._commander.join(timeout=2.0)
        self.link.close()
        self.child.stop(timeout=5.0)


def estop_latency(b: Bench, trials: int) -> list[float]:
    out = []
    for _ in range(trials):
        b.walk()
        time.sleep(0.3)
        t = b.request("ESTOP")
        out.append(b.wait_mode("ESTOP", t) - t)
        t = b.request("RESET")
        b.wait_mode("STAND", t)
    return out


def watchdog_latency(b: Bench, trials: int) -> list[float]:
    out = []
    for _ in range(trials):
        b.walk()
        time.sleep(0.3)
        b.walking.clear()
        time.sleep(COMMAND_PERIOD_S * 1.5)  # the commander's last send is now in last_cmd_t
        t_last = b.last_cmd_t
        out.append(b.wait_mode("SAFE_STOP", t_last) - t_last)
    return out


def oversized(b: Bench, trials: int) -> dict[str, Any]:
    from wire.protocol import cmd_key

    b.walk()
    worst: dict[str, list[float]] = {"100_B": [], "100_MB": []}
    rss0 = b.rss_kb()
    for _ in range(trials):
        for label, n in (("100_B", 100), ("100_MB", 100_000_000)):
            proc = subprocess.Popen(
                [sys.executable, "-c", ATTACKER, b.endpoint, cmd_key(ROBOT_ID), str(n)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
            assert proc.stdout is not None and proc.stdin is not None
            proc.stdout.readline()
            time.sleep(1.2)  # the attacker's own start-up leaves the stats window
            t = time.monotonic()
            proc.stdin.write("go\n")
            proc.stdin.flush()
            proc.stdout.readline()
            time.sleep(1.0)
            proc.wait(timeout=30)
            states = b.states_between(t, t + 1.0)
            if any(s.mode.name != "WALK" for s in states):
                raise RuntimeError(f"the robot stopped walking after the {label} message")
            worst[label].append(max(s.period_max_s for s in states))
    rss1 = b.rss_kb()
    return {
        "worst_period_100_B": _ms(worst["100_B"]),
        "worst_period_100_MB": _ms(worst["100_MB"]),
        "rss_growth_mb": round((rss1 - rss0) / 1024, 1),
        "trials": trials,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20, help="trials per stop (default 20)")
    parser.add_argument(
        "--oversized-trials", type=int, default=5, help="100 B / 100 MB pairs (default 5)"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        b = Bench(Path(tmp))
        try:
            estop = estop_latency(b, args.trials)
            watchdog = watchdog_latency(b, args.trials)
            big = oversized(b, args.oversized_trials)
        finally:
            b.close()
    result = {
        "what": "stop latencies and oversized messages vs a real salamander onboard (mujoco, "
        "real time, 200 Hz), monotonic clocks in the test process, zenoh on loopback",
        "estop_to_estop_state": _ms(estop),
        "watchdog_last_cmd_to_safe_stop_state": _ms(watchdog),
        "watchdog_beyond_timeout": _ms([w - b.cmd_timeout for w in watchdog]),
        "cmd_timeout_s": b.cmd_timeout,
        "control_period_ms": b.period_ms,
        "oversized": big,
    }
    merge("safety", result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
