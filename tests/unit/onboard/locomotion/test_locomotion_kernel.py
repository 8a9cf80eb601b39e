"""The compiled controller tick gives the pure-Python reference's joint targets (within 1e-9 rad)."""

from __future__ import annotations

import numpy as np
import pytest

from hal.robot import RobotDescription
from onboard.locomotion import kernel
from onboard.locomotion.controller import KERNEL_ENV, LocomotionController, resolve_kernel
from onboard.locomotion.kinematics import LegKinematics
from wire.command import STOP, LocomotionCommand

RATE = 200.0
TOLERANCE_RAD = 1e-9


def high_level_sequence(seed: int, seconds: float) -> list[LocomotionCommand]:
    """One command per tick as the planner sends them: a new one every 0.1 s, held between.

    Walks, turns both ways, backs up, stops, bends the spine and asks for more than the limits.
    """
    rng = np.random.default_rng(seed)
    per_command = round(0.1 * RATE)
    out: list[LocomotionCommand] = []
    while len(out) < seconds * RATE:
        kind = rng.integers(6)
        if kind == 0:
            cmd = LocomotionCommand()
        elif kind == 1:
            cmd = LocomotionCommand(*rng.uniform(-0.3, 0.3, 3))  # beyond the limits: clipped
        else:
            cmd = LocomotionCommand(
                float(rng.uniform(0.0, 0.08)),
                float(rng.uniform(0.0, 0.08)),
                float(rng.uniform(-0.1, 0.1)),
            )
        out.extend([cmd] * per_command * int(rng.integers(1, 15)))
    return out


def run(ctrl: LocomotionController, cmds: list[LocomotionCommand]) -> np.ndarray:
    return np.array([ctrl.step(k / RATE, cmd) for k, cmd in enumerate(cmds)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_tick_matches_the_python_reference_over_a_command_sequence(
    robot: RobotDescription, kin: LegKinematics, seed: int
) -> None:
    cmds = high_level_sequence(seed, 20.0)
    compiled = LocomotionController(robot, kinematics=kin, kernel="compiled")
    reference = LocomotionController(robot, kinematics=kin, kernel="python")
    a, b = run(compiled, cmds), run(reference, cmds)
    assert np.max(np.abs(a - b)) <= TOLERANCE_RAD


def test_compiled_status_matches_the_python_reference(
    robot: RobotDescription, kin: LegKinematics
) -> None:
    cmds = high_level_sequence(3, 3.0)
    compiled = LocomotionController(robot, kinematics=kin, kernel="compiled")
    reference = LocomotionController(robot, kinematics=kin, kernel="python")
    for k, cmd in enumerate(cmds):
        compiled.step(k / RATE, cmd)
        reference.step(k / RATE, cmd)
        c, r = compiled.status, reference.status
        assert c.phase == pytest.approx(r.phase, abs=1e-12)
        assert c.activity == pytest.approx(r.activity, abs=1e-12)
        assert c.applied.left == pytest.approx(r.applied.left, abs=1e-12)
        assert np.array_equal(c.stance, r.stance)
        assert np.allclose(c.ik_error_m, r.ik_error_m, atol=1e-9)


def test_a_reset_warm_start_is_honoured_by_the_compiled_tick(
    robot: RobotDescription, kin: LegKinematics
) -> None:
    q0 = robot.home_qpos(kin.model) + 0.05
    cmd = LocomotionCommand(0.06, 0.04, 0.05)
    compiled = LocomotionController(robot, kinematics=kin, kernel="compiled")
    reference = LocomotionController(robot, kinematics=kin, kernel="python")
    compiled.reset(q0)
    reference.reset(q0)
    a, b = run(compiled, [cmd] * 400), run(reference, [cmd] * 400)
    assert np.max(np.abs(a - b)) <= TOLERANCE_RAD


def test_chain_forward_kinematics_match_mujoco(kin: LegKinematics) -> None:
    chain = kin.chain()
    rng = np.random.default_rng(0)
    feet, cols = np.empty((4, 3)), np.empty((4, 4, 3))
    anchors, axes = np.empty((4, 3)), np.empty((4, 3))
    for _ in range(20):
        q = kin.home_legs() + rng.uniform(-0.6, 0.6, (4, 4))
        ref_feet, ref_cols = kin.forward_columns(q.tolist())
        for k in range(4):
            kernel._leg_fk(
                k, q, chain.kind, chain.joint, chain.vec, chain.mat, chain.axis, chain.count,
                chain.qpos0, chain.site, feet, cols[k], anchors, axes,
            )  # fmt: skip
        assert np.allclose(feet, np.array(ref_feet), atol=1e-12)
        assert np.allclose(cols, np.array(ref_cols), atol=1e-12)


def test_an_unknown_kernel_name_is_refused_naming_the_choices() -> None:
    with pytest.raises(ValueError, match=r"'fast'.*auto, compiled, python"):
        resolve_kernel("fast")


def test_the_environment_variable_selects_the_python_reference(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(KERNEL_ENV, "python")
    assert resolve_kernel() == "python"


def test_one_kernel_call_advances_several_robots_as_separate_controllers_do(
    robot: RobotDescription, kin: LegKinematics
) -> None:
    cmds = [LocomotionCommand(0.06, 0.06, 0.0), LocomotionCommand(0.08, 0.02, -0.1), STOP]
    singles = [LocomotionController(robot, kinematics=kin, kernel="compiled") for _ in cmds]
    n, c = len(cmds), singles[0]
    state = np.zeros((n, kernel.STATE_SIZE))
    q = np.repeat(c._q_arr, n, axis=0)
    err, stance, out = np.zeros((n, 4)), np.ones((n, 4)), np.zeros((n, len(robot.joint_names)))
    cmd = np.array([[x.left, x.right, x.spine] for x in cmds])
    for k in range(300):
        kernel.tick(np.full(n, k / RATE), cmd, state, q, err, stance, out, *c._compiled_args)
        for r, single in enumerate(singles):
            assert np.array_equal(out[r], single.step(k / RATE, cmds[r]))
