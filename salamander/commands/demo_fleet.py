"""`salamander demo --robots N` and `demo --secure DIR`: a fleet through one zenoh router.

One `salamander router` listens on a free 127.0.0.1 port; each robot is a `salamander onboard
--driver mujoco` and a `salamander offboard` of its own robot id (``<id>-1`` ... ``<id>-N``), both
in client mode behind the router, so the router's access control sees every message. Each robot
simulates its own world, placed ``LANE_M`` beside the previous one in the mocap frame (its
mocap mock's ``world_y_m``), and follows its own copy of the path shifted by the same lane (a
waypoint file per robot), so the robots walk side by side. With ``--secure DIR`` every process uses mutual
TLS with its role's identity from DIR (made there with `salamander keys init` when DIR is new or
empty), and since a planner may not arm, the demo arms each robot as the operator with
`salamander arm`; without it the planners arm their robots (``--arm``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from salamander.commands.demo import onboard_config_file
from salamander.commands.onboard import READY_LINE
from simulation.processes import Child, ChildError, child_failed, cpu_seconds, cpu_share, free_port

ROUTER_READY = "router ready"
#: lateral distance between the robots' worlds and paths, m
LANE_M = 1.0


def lane_y(ids: list[str], robot_id: str) -> float:
    """The y of ``robot_id``'s world and path in the mocap frame, m."""
    return ids.index(robot_id) * LANE_M


def lane_path(args: argparse.Namespace, ids: list[str], robot_id: str, tmpdir: Path) -> str:
    """A waypoint file of ``args.path`` shifted into ``robot_id``'s lane."""
    from offboard.paths import make_path
    from offboard.simulated_config import load_simulated_config

    hl = load_simulated_config(args.config).highlevel
    points = make_path(args.path, hl.path.spacing, hl.path).points
    out = tmpdir / f"path-{robot_id}.csv"
    y = lane_y(ids, robot_id)
    out.write_text("x,y\n" + "".join(f"{float(px)!r},{float(py) + y!r}\n" for px, py in points))
    return str(out)


def robot_ids(base: str, n: int) -> list[str]:
    """The fleet's robot ids: ``base`` alone for one robot, else ``base-1`` ... ``base-n``."""
    return [base] if n == 1 else [f"{base}-{i + 1}" for i in range(n)]


def prepare_keys(directory: Path, ids: list[str]) -> None:
    """Make the fleet's keys in a new or empty ``directory``; else check it holds them."""
    from typedconfig import ConfigError
    from wire.keystore import fleet_names, init_keys
    from wire.security import SecurityError, roster

    try:
        if not directory.exists() or not any(directory.iterdir()):
            init_keys(directory, ids)
            return
        names = roster(directory)
    except SecurityError as exc:
        raise ConfigError("--secure", "", str(exc)) from None
    missing = [n for n in fleet_names(ids) if n not in names]
    if missing:
        raise ConfigError(
            "--secure",
            "",
            f"{directory} has no certificate for {', '.join(missing)}; add them with `salamander "
            f"keys add NAME --role ROLE --dir {directory}` or use a new directory",
        )


@dataclass
class Fleet:
    """The running processes of a fleet demo; ``stop()`` ends them all."""

    endpoint: str
    secure: list[str]
    env: dict[str, str]
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, argv: list[str]) -> Child:
        """Start ``salamander argv`` (with the link flags) as child ``name``."""
        child = Child(name, [*argv, *self.secure], self.env)
        self.children.append(child)
        return child

    def client(self, robot_id: str) -> list[str]:
        """The link flags of a process of ``robot_id`` behind the router."""
        return ["--robot-id", robot_id, "--zenoh-mode", "client", "--zenoh-connect", self.endpoint]

    def stop(self) -> None:
        """Stop every child, the last started first."""
        for c in reversed(self.children):
            c.stop()


def start_fleet(
    args: argparse.Namespace, ids: list[str], tmpdir: Path, keys: Path | None
) -> tuple[Fleet, dict[str, Child]]:
    """Router and onboards up and ready; the fleet and each robot's onboard child."""
    import yaml

    from offboard.simulated_config import load_simulated_config

    cfg = load_simulated_config(args.config)
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    fleet = Fleet(endpoint, [] if keys is None else ["--secure", str(keys)], env)
    router = fleet.start("router", ["router", "--listen", endpoint])
    if not router.wait_for_line(ROUTER_READY, args.ready_timeout):
        fleet.stop()
        raise child_failed(router, f"did not print {ROUTER_READY!r} within {args.ready_timeout} s")
    onboards: dict[str, Child] = {}
    log = ["--log", args.log] if args.log else []
    for rid in ids:
        conf = onboard_config_file(args.onboard_config, cfg.sim_mocap, args.seed, tmpdir)
        path = tmpdir / f"onboard-{rid}.yaml"
        data = yaml.safe_load(conf.read_text())
        # Behind the router the onboard is a client: it listens nowhere.
        data["link"] = {**(data.get("link") or {}), "listen": []}
        data["sim_mocap"]["world_y_m"] = lane_y(ids, rid)
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        onboards[rid] = fleet.start(
            f"onboard {rid}",
            [
                "onboard",
                "--driver",
                "mujoco",
                "--config",
                str(path),
                "--robot",
                args.robot,
                *fleet.client(rid),
                *log,
            ],
        )
    for child in onboards.values():
        if not child.wait_for_line(READY_LINE, args.ready_timeout):
            fleet.stop()
            raise child_failed(child, f"did not print {READY_LINE!r} within {args.ready_timeout} s")
    return fleet, onboards


def start_planners(
    args: argparse.Namespace, fleet: Fleet, ids: list[str], tmpdir: Path
) -> dict[str, Child]:
    """One offboard per robot, then (secure) the operator's arm of each robot."""
    planners = {}
    log = ["--log", args.log] if args.log else []
    for rid in ids:
        argv = [
            "offboard",
            "--path",
            lane_path(args, ids, rid, tmpdir),
            "--controller",
            args.controller,
            "--robot",
            args.robot,
            *fleet.client(rid),
            "--json",
            "--trajectory",
            str(tmpdir / f"trajectory-{rid}.csv"),
            *log,
        ]
        if not fleet.secure:
            argv.append("--arm")  # the demo is the operator; plaintext, the planner arms
        if args.config:
            argv += ["--config", args.config]
        if args.seconds_max is not None:
            argv += ["--seconds-max", str(args.seconds_max)]
        planners[rid] = fleet.start(f"offboard {rid}", argv)
    if fleet.secure:
        arms = {
            rid: fleet.start(f"arm {rid}", ["arm", *fleet.client(rid), "--timeout", "30"])
            for rid in ids
        }
        for rid, child in arms.items():
            child.proc.wait(60.0)
            if child.proc.returncode != 0:
                raise child_failed(child, f"could not arm robot {rid}")
    return planners


def collect(
    fleet: Fleet, onboards: dict[str, Child], planners: dict[str, Child]
) -> dict[str, dict[str, Any]]:
    """Wait for every planner; each robot's metrics (and the CPU share of its processes)."""
    cpu0 = {c.name: (cpu_seconds(c.pid), time.monotonic()) for c in fleet.children}
    cpu1: dict[str, tuple[float | None, float]] = {}
    while any(p.proc.poll() is None for p in planners.values()):
        for rid, child in onboards.items():
            if child.proc.poll() is not None and planners[rid].proc.poll() is None:
                raise child_failed(child, "exited while its offboard was running")
        for c in fleet.children:
            if c.proc.poll() is None:
                cpu1[c.name] = (cpu_seconds(c.pid), time.monotonic())
        time.sleep(0.2)
    results = {}
    for rid, child in planners.items():
        lines = [ln for ln in child.stdout_text().splitlines() if ln.startswith("{")]
        if child.proc.returncode not in (0, 1) or not lines:
            raise child_failed(child, "ended without printing its metrics")
        result = json.loads(lines[-1])
        result["cpu_share"] = {
            side: cpu_share(cpu0.get(f"{side} {rid}"), cpu1.get(f"{side} {rid}"))
            for side in ("onboard", "offboard")
        }
        results[rid] = result
    results_router = cpu_share(cpu0.get("router"), cpu1.get("router"))
    for r in results.values():
        r["cpu_share"]["router"] = results_router
    return results


def run_fleet(args: argparse.Namespace) -> dict[str, Any]:
    """Run the fleet to the end of every robot's path; the summary (raises ChildError)."""
    from hal.robot import load_robot

    ids = robot_ids(load_robot(args.robot).robot_id, args.robots)
    keys = None if args.secure is None else Path(args.secure)
    if keys is not None:
        prepare_keys(keys, ids)
    with tempfile.TemporaryDirectory(prefix="salamander-fleet-") as tmp:
        tmpdir = Path(tmp)
        fleet, onboards = start_fleet(args, ids, tmpdir, keys)
        try:
            planners = start_planners(args, fleet, ids, tmpdir)
            robots = collect(fleet, onboards, planners)
            for child in onboards.values():
                if child.proc.poll() is not None:
                    raise child_failed(child, "exited before the end of the run")
        finally:
            fleet.stop()
        if args.plot:
            _plot_runs(args, ids, tmpdir, robots)
    return {
        "completed": all(r.get("completed") for r in robots.values()),
        "robots": robots,
        "path": args.path,
        "controller": args.controller,
        "seed": args.seed,
        "endpoint": fleet.endpoint,
        "secure": keys is not None,
    }


def _plot_runs(
    args: argparse.Namespace, ids: list[str], tmpdir: Path, robots: dict[str, Any]
) -> None:
    import numpy as np

    from offboard.evaluation import EpisodeResult, plot_runs
    from offboard.metrics import TrackingMetrics
    from offboard.paths import make_path
    from offboard.simulated_config import load_simulated_config

    hl = load_simulated_config(args.config).highlevel
    fields = TrackingMetrics.__dataclass_fields__
    runs = []
    for rid in ids:
        path = make_path(str(tmpdir / f"path-{rid}.csv"), hl.path.spacing, hl.path)
        csv = tmpdir / f"trajectory-{rid}.csv"
        xy = (
            np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
            if csv.exists()
            else np.zeros((0, 2))
        )
        metrics = TrackingMetrics(**{k: robots[rid][k] for k in fields})
        runs.append((rid, EpisodeResult(metrics, path, xy.reshape(-1, 2), np.zeros((0, 3)), 0.0)))
    plot_runs(runs, args.plot, f"fleet demo on {args.path}, {len(ids)} robots")


def print_fleet(out: dict[str, Any], as_json: bool) -> None:
    """Per-robot metrics, one block per robot (or one JSON object)."""
    if as_json:
        print(json.dumps(out))
        return
    for rid, r in out["robots"].items():
        print(f"robot {rid}")
        for k, v in r.items():
            print(f"  {k:20s} {v}")
    for k in ("completed", "path", "controller", "seed", "endpoint", "secure"):
        print(f"{k:22s} {out[k]}")
    sys.stdout.flush()


__all__ = ["ChildError", "print_fleet", "robot_ids", "run_fleet"]
