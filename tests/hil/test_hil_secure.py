"""A secure link, from outside: real onboards over tls/127.0.0.1, peers with their own sessions.

The keys come from `salamander keys init`; the test peers are DocSessions (their own struct
packing, zenoh's documented TLS settings), so what is checked is what docs/security.md promises
to anyone who connects: mutual TLS, access control by role and the identity-bound lease.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from salamander.commands.onboard import READY_LINE
from simulation.processes import Child, free_port
from tests.cli import salamander
from tests.hil.doc_peer import (
    ESTOP_ARM,
    ESTOP_LATCH,
    ESTOP_RESET,
    FLAG_STOP,
    STATE,
    DocSession,
    parse,
    state_fields,
    tls_identity,
)
from tests.hil.rig import READY_TIMEOUT_S, _env

pytestmark = pytest.mark.hil

ROBOT = "hil"
OTHER = "B"


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A keys directory for robots ``hil`` and ``B`` made by `salamander keys init`."""
    directory = tmp_path_factory.mktemp("secure") / "keys"
    done = salamander("keys", "init", str(directory), "--robot-id", ROBOT, "--robot-id", OTHER)
    assert done.returncode == 0, done.stderr
    return directory


class Robot:
    """A secure onboard and the latest State seen by an observer session."""

    def __init__(self, keys: Path, children: list[Child]) -> None:
        self.keys = keys
        self.endpoint = f"tls/127.0.0.1:{free_port()}"
        child = Child(
            "onboard",
            [
                "onboard",
                "--driver",
                "mujoco",
                "--robot-id",
                ROBOT,
                "--secure",
                str(keys),
                "--zenoh-listen",
                self.endpoint,
            ],
            _env(),
        )
        children.append(child)
        if not child.wait_for_line(READY_LINE, READY_TIMEOUT_S):
            pytest.fail(f"onboard did not get ready:\n{child.stderr_tail()}")
        self.sessions: list[DocSession] = []
        self._lock = threading.Lock()
        self._state: dict | None = None
        self._seen = threading.Event()
        self.observer = self.session("observer")
        self.observer.subscribe("state", self._on_state)
        self.wait(lambda s: True)

    def session(self, name: str, robot_id: str = ROBOT) -> DocSession:
        """A DocSession with identity ``name`` connected to the onboard."""
        s = DocSession(self.endpoint, robot_id, tls=tls_identity(str(self.keys), name))
        self.sessions.append(s)
        return s

    def _on_state(self, payload: bytes) -> None:
        msg = parse(payload)
        if msg.type == STATE:
            with self._lock:
                self._state = state_fields(msg.payload)
            self._seen.set()

    def state(self) -> dict:
        """The newest State."""
        with self._lock:
            assert self._state is not None
            return dict(self._state)

    def wait(self, ok: Callable[[dict], bool], timeout: float = 10.0) -> dict:
        """The first State satisfying ``ok``; fails the test after ``timeout``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._seen.wait(0.05):
                state = self.state()
                if ok(state):
                    return state
        pytest.fail(f"no State satisfied the condition within {timeout} s (last: {self._state})")

    def arm(self) -> None:
        """Arm as the operator and wait until the State says so."""
        op = self.session("operator")
        op.heartbeat()
        op.estop(ESTOP_ARM)
        self.wait(lambda s: s["armed"])

    def close(self) -> None:
        """Close every test session."""
        for s in self.sessions:
            s.close()


@pytest.fixture
def secure_onboard(keys: Path) -> Iterator[Robot]:
    """A secure onboard for robot ``hil``; teardown stops it and checks nothing is left."""
    children: list[Child] = []
    r = Robot(keys, children)
    try:
        yield r
    finally:
        r.close()
        for child in children:
            child.stop(timeout=5.0)
        assert all(c.proc.poll() is not None for c in children)


def drive(session: DocSession, seconds: float, flags: int = 0) -> None:
    """Send commands (and heartbeats) at 50 Hz for ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        session.command(0.04, 0.04, 0.0, flags)
        time.sleep(0.02)


def test_a_session_without_a_certificate_of_the_ca_cannot_connect(
    secure_onboard: Robot, tmp_path: Path
) -> None:
    import zenoh

    plain = zenoh.Config()
    plain.insert_json5("mode", '"client"')
    plain.insert_json5("connect/endpoints", json.dumps([secure_onboard.endpoint]))
    plain.insert_json5(
        "transport/link/tls/root_ca_certificate", json.dumps(str(secure_onboard.keys / "ca.crt"))
    )
    with pytest.raises(zenoh.ZError):
        zenoh.open(plain)
    other = tmp_path / "other-ca"
    assert salamander("keys", "init", str(other), "--robot-id", ROBOT).returncode == 0
    # A complete identity of the same name, signed by another CA, trusting the robot's CA.
    forged = tls_identity(str(other), "operator", ca_dir=str(secure_onboard.keys))
    with pytest.raises(zenoh.ZError):
        DocSession(secure_onboard.endpoint, ROBOT, tls=forged, mode="client")


def test_an_observer_receives_state_but_its_estop_reset_and_commands_do_not_reach_the_robot(
    secure_onboard: Robot,
) -> None:
    secure_onboard.observer.estop(ESTOP_LATCH)
    time.sleep(0.5)
    assert secure_onboard.state()["mode"] == "STAND"
    secure_onboard.arm()
    drive(secure_onboard.observer, 1.0)
    state = secure_onboard.state()
    assert (state["mode"], state["has_cmd"]) == ("STAND", False)
    secure_onboard.session("operator").estop(ESTOP_LATCH)
    secure_onboard.wait(lambda s: s["mode"] == "ESTOP")
    secure_onboard.observer.heartbeat()
    secure_onboard.observer.estop(ESTOP_RESET)
    time.sleep(0.5)
    assert secure_onboard.state()["mode"] == "ESTOP"


def test_a_planner_of_another_robot_cannot_command_this_one(secure_onboard: Robot) -> None:
    secure_onboard.arm()
    intruder = secure_onboard.session(f"planner-{OTHER}")
    drive(intruder, 1.0)
    state = secure_onboard.state()
    assert (state["mode"], state["has_cmd"]) == ("STAND", False)
    drive(secure_onboard.session(f"planner-{ROBOT}"), 1.0)
    assert secure_onboard.state()["mode"] == "WALK"


def test_a_copied_session_id_from_another_identity_does_not_take_the_lease(
    secure_onboard: Robot,
) -> None:
    secure_onboard.arm()
    planner = secure_onboard.session(f"planner-{ROBOT}")
    stop = threading.Event()

    def walk() -> None:
        while not stop.is_set():
            planner.command(0.04, 0.04)
            time.sleep(0.02)

    walker = threading.Thread(target=walk)
    walker.start()
    try:
        secure_onboard.wait(lambda s: s["mode"] == "WALK")
        # The operator may command (teleop) but not as the planner's session: same id, seqs ahead.
        thief = secure_onboard.session("operator")
        thief.sid, thief.seq = planner.sid, planner.seq + 1000
        drive(thief, 1.5, FLAG_STOP)
        state = secure_onboard.state()
        assert state["mode"] == "WALK"
        assert state["rejections"].get("lease", 0) > 0
        # Its heartbeats under that session id are refused too (the session is the planner's).
        assert state["rejections"].get("permission", 0) > 0
    finally:
        stop.set()
        walker.join()


def test_salamander_estop_and_arm_work_over_the_secure_link(secure_onboard: Robot) -> None:
    link = [
        "--robot-id",
        ROBOT,
        "--secure",
        str(secure_onboard.keys),
        "--zenoh-connect",
        secure_onboard.endpoint,
    ]
    done = salamander("arm", *link)
    assert done.returncode == 0, done.stderr
    secure_onboard.wait(lambda s: s["armed"])
    done = salamander("estop", *link)
    assert done.returncode == 0, done.stderr
    secure_onboard.wait(lambda s: s["mode"] == "ESTOP")
    as_planner = salamander(
        "estop", "--reset", *link, "--identity", f"planner-{ROBOT}", "--timeout", "1"
    )
    assert as_planner.returncode == 1
    assert secure_onboard.state()["mode"] == "ESTOP"
    done = salamander("estop", "--reset", *link)
    assert done.returncode == 0, done.stderr
    secure_onboard.wait(lambda s: s["mode"] == "STAND")


def test_the_onboard_refuses_a_plaintext_endpoint_off_loopback() -> None:
    done = salamander(
        "onboard",
        "--driver",
        "mujoco",
        "--zenoh-listen",
        f"tcp/0.0.0.0:{free_port()}",
        "--seconds",
        "1",
    )
    assert done.returncode == 2
    assert "--secure DIR" in done.stderr and "--insecure" in done.stderr


def test_an_insecure_onboard_off_loopback_says_so_in_its_log_and_state() -> None:
    port = free_port()
    child = Child(
        "onboard",
        [
            "onboard",
            "--driver",
            "mujoco",
            "--robot-id",
            ROBOT,
            "--insecure",
            "--zenoh-listen",
            f"tcp/0.0.0.0:{port}",
        ],
        _env(),
    )
    try:
        assert child.wait_for_line(READY_LINE, READY_TIMEOUT_S), child.stderr_tail()
        seen: list[dict] = []
        with DocSession(f"tcp/127.0.0.1:{port}", ROBOT) as peer:
            peer.subscribe("state", lambda p: seen.append(state_fields(parse(p).payload)))
            deadline = time.monotonic() + 10.0
            while not seen and time.monotonic() < deadline:
                time.sleep(0.05)
        assert seen, "no State from the insecure onboard"
        assert any(f.startswith("insecure link:") for f in seen[-1]["faults"])
        assert "insecure link" in child.stderr_tail(50)
    finally:
        child.stop(timeout=5.0)


@pytest.mark.slow
def test_the_secure_demo_completes_the_straight_path(keys: Path) -> None:
    done = salamander(
        "demo",
        "--secure",
        str(keys.parent / "demo-keys"),
        "--path",
        "straight",
        "--controller",
        "sac-ic",
        "--json",
        timeout=300.0,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["secure"] and out["completed"]


@pytest.mark.slow
def test_in_a_fleet_monitor_shows_every_robot_and_an_estop_stops_only_its_robot(
    tmp_path: Path,
) -> None:
    import argparse

    from salamander.commands.demo_fleet import collect, robot_ids, start_fleet, start_planners

    # A planner whose robot was stopped waits for a reset until its time runs out.
    args = argparse.Namespace(
        config=None,
        onboard_config=None,
        seed=0,
        robot="salamander",
        log=None,
        ready_timeout=READY_TIMEOUT_S,
        path="straight",
        controller="sac-ic",
        seconds_max=45.0,
    )
    ids = robot_ids("salamander", 2)
    fleet, onboards = start_fleet(args, ids, tmp_path, None)
    try:
        planners = start_planners(args, fleet, ids, tmp_path)
        watch = salamander(
            "monitor",
            "--robot-id",
            "*",
            "--json",
            "--count",
            "40",
            "--zenoh-mode",
            "client",
            "--zenoh-connect",
            fleet.endpoint,
        )
        assert watch.returncode == 0, watch.stderr
        assert {json.loads(ln)["robot_id"] for ln in watch.stdout.splitlines()} == set(ids)
        time.sleep(6.0)  # both walking
        done = salamander("estop", *fleet.client(ids[1]))
        assert done.returncode == 0, done.stderr
        robots = collect(fleet, onboards, planners)
    finally:
        fleet.stop()
    assert robots[ids[0]]["completed"]
    assert not robots[ids[1]]["completed"]
    assert robots[ids[1]]["onboard"]["mode"] == "ESTOP"


@pytest.mark.slow
def test_a_secure_fleet_of_three_tracks_like_the_single_robot_demo(keys: Path) -> None:
    fleet = salamander(
        "demo",
        "--robots",
        "3",
        "--secure",
        str(keys.parent / "fleet-keys"),
        "--path",
        "straight",
        "--json",
        timeout=400.0,
    )
    assert fleet.returncode == 0, fleet.stderr[-3000:]
    single = salamander("demo", "--path", "straight", "--json", timeout=300.0)
    assert single.returncode == 0, single.stderr[-3000:]
    robots = json.loads(fleet.stdout.strip().splitlines()[-1])["robots"]
    rms = json.loads(single.stdout.strip().splitlines()[-1])["rms_cross_track_m"]
    assert len(robots) == 3 and all(r["completed"] for r in robots.values())
    assert all(abs(r["rms_cross_track_m"] - rms) < 0.01 for r in robots.values())
