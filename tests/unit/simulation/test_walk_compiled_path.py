"""A walk recorded in compiled calls is the walk recorded tick by tick, bit for bit.

Both paths run the same controller kernel and the same sequence of MuJoCo ``mj_step`` calls,
so every recorded value and the walk report (all but its wall-clock ``rtf``) are equal.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.drivers import mujoco_kernel
from hal.errors import DriverIOError
from hal.robot import load_robot
from onboard.locomotion.config import load_locomotion_config
from salamander.commands.walk import measure
from simulation.lockstep import LockstepRobot, WalkRecorder
from wire.command import LocomotionCommand

compiled_only = pytest.mark.skipif(
    not mujoco_kernel.AVAILABLE, reason="needs numba and MuJoCo's shared library"
)

STRAIGHT = LocomotionCommand(0.06, 0.06, 0.0)
TURNING = LocomotionCommand(0.07, 0.03, 0.1)
COMMANDS = pytest.mark.parametrize("cmd", [STRAIGHT, TURNING], ids=["straight", "turning"])


def _recorded(rec: WalkRecorder, sim: LockstepRobot) -> dict[str, np.ndarray]:
    d = sim.driver.data
    return {
        "t": rec.t.copy(),
        "sites": rec.state.sites[: rec.n].copy(),
        "xmat": rec.state.xmat[: rec.n].copy(),
        "quat": rec.quaternions().copy(),
        "com": rec.com.copy(),
        "stance": rec.stance.copy(),
        "contacts": rec.contacts.copy(),
        "qpos": d.qpos.copy(),
        "qvel": d.qvel.copy(),
        "ticks": np.array(sim.ticks),
        "clamped": np.array(sim.driver.counters.total),
    }


def _walk(cmd: LocomotionCommand, chunks: list[int], planned: bool) -> dict[str, np.ndarray]:
    with LockstepRobot() as sim:
        sim.reset()
        rec = WalkRecorder(sim, sum(chunks), contact_every=4)
        assert rec.planned or not planned
        rec.planned = planned
        for n in chunks:
            rec.walk(cmd, n)
        return _recorded(rec, sim)


def _assert_same(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    for key, value in want.items():
        assert np.array_equal(got[key], value), key


@compiled_only
@COMMANDS
def test_compiled_calls_record_the_tick_by_tick_walk_bit_for_bit(cmd: LocomotionCommand) -> None:
    # Uneven calls: contact samples and rows continue across call boundaries.
    chunks = [1, 50, 137, 212, 200]
    _assert_same(_walk(cmd, chunks, planned=True), _walk(cmd, chunks, planned=False))


@compiled_only
@COMMANDS
def test_the_walk_report_of_the_compiled_path_equals_the_tick_by_tick_report(
    cmd: LocomotionCommand,
) -> None:
    robot = load_robot()
    cfg = load_locomotion_config(robot)
    fast = measure(robot, cfg, cmd, 3.0, 200.0)
    reference = measure(robot, cfg, cmd, 3.0, 200.0, tick_by_tick=True)
    for clock in ("rtf", "rtf_cpu"):
        assert fast.pop(clock) > 0.0
        reference.pop(clock)
    assert fast == reference


def test_without_the_compiled_periods_a_recorded_sequence_equals_the_walk_tick_by_tick(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    chunks = [30, 70]
    want = _walk(TURNING, chunks, planned=False)
    with LockstepRobot() as sim:
        sim.reset()
        rec = WalkRecorder(sim, sum(chunks), contact_every=4)
        rec.planned = True
        monkeypatch.setattr(mujoco_kernel, "AVAILABLE", False)  # the driver's Python rows
        for n in chunks:
            rec.walk(TURNING, n)
        _assert_same(_recorded(rec, sim), want)


def test_with_a_step_hook_a_recorded_sequence_equals_the_walk_tick_by_tick() -> None:
    chunks = [40, 60]
    want = _walk(STRAIGHT, chunks, planned=False)
    calls = []
    with LockstepRobot(step_hook=lambda m, d: calls.append(d.time)) as sim:
        sim.reset()
        rec = WalkRecorder(sim, sum(chunks), contact_every=4)
        assert not rec.planned  # a hook runs per period, so by default the walk goes tick by tick
        rec.planned = True  # the driver's per-write rows
        for n in chunks:
            rec.walk(STRAIGHT, n)
        _assert_same(_recorded(rec, sim), want)
    assert len(calls) == sum(chunks)


@compiled_only
def test_the_state_views_read_what_the_bindings_read() -> None:
    with LockstepRobot() as sim:
        sim.reset()
        d = sim.driver.data
        views = mujoco_kernel.state_views(d)
        assert views is not None
        ncon, time, geoms = views
        for _ in range(60):
            sim.tick(TURNING)
            assert ncon[0] == d.ncon
            assert time[0] == d.time
            assert np.array_equal(geoms[: d.ncon], d.contact.geom)


@pytest.mark.parametrize("planned", [True, False], ids=["planned", "tick_by_tick"])
def test_a_diverged_period_is_not_recorded(
    planned: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the cwd
    with LockstepRobot() as sim:
        sim.reset()
        rec = WalkRecorder(sim, 10)
        rec.planned = planned
        rec.walk(STRAIGHT, 3)
        sim.driver.data.qvel[:] = 1e300  # the next physics step flags a bad velocity
        with pytest.raises(DriverIOError, match="diverged"):
            rec.walk(STRAIGHT, 5)
        assert rec.n == 3


def test_recording_in_compiled_periods_without_the_state_views_names_the_fallback() -> None:
    with LockstepRobot() as sim:
        sim.reset()
        core = sim.driver.sim
        core._contacts_at = None  # as when this MuJoCo build's fields are not found
        rec = WalkRecorder(sim, 4)
        assert not rec.planned
        with pytest.raises(RuntimeError, match="record tick by tick"):
            core.run_clamped(
                np.zeros((1, 19)),
                2,
                np.zeros(19),
                np.zeros((3, 19)),
                sim.period,
                1.0,
                np.empty((1, 19)),
                np.zeros((3, 19), np.int64),
                (True, np.ones(19), np.zeros(19)),
                np.zeros(1, bool),
                np.empty((1, 3)),
                np.empty((1, 9)),
                rec.state,
            )


def test_with_the_pure_python_controller_the_walk_goes_tick_by_tick(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from onboard.locomotion.controller import KERNEL_ENV

    monkeypatch.setenv(KERNEL_ENV, "python")
    with LockstepRobot() as sim:
        sim.reset()
        rec = WalkRecorder(sim, 50)
        assert not rec.planned
        rec.walk(TURNING, 50)
        assert rec.n == 50
        assert sim.ticks == 50
