"""The locomotion controller: (t, command) -> 19 joint targets, smooth and inside the limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.robot import RobotDescription
from onboard.locomotion.controller import LocomotionController
from wire.command import LocomotionCommand

RATE = 200.0


@pytest.fixture(scope="module")
def controller(robot: RobotDescription) -> LocomotionController:
    return LocomotionController(robot)


def run(ctrl: LocomotionController, cmds: list[tuple[float, LocomotionCommand]]) -> np.ndarray:
    ctrl.reset()
    out, t = [], 0.0
    for seconds, cmd in cmds:
        for _ in range(int(seconds * RATE)):
            out.append(ctrl.step(t, cmd))
            t += 1.0 / RATE
    return np.array(out)


def test_standing_holds_the_home_pose(controller: LocomotionController) -> None:
    q = run(controller, [(1.0, LocomotionCommand())])
    np.testing.assert_allclose(q[-1], controller.q_home, atol=1e-3)


def test_targets_stay_inside_the_yaml_limits_while_walking(
    controller: LocomotionController, robot: RobotDescription
) -> None:
    q = run(
        controller,
        [(3.0, LocomotionCommand(0.08, 0.08, 0.3)), (3.0, LocomotionCommand(-0.08, 0.08, -0.3))],
    )
    assert np.isfinite(q).all()
    assert (q >= robot.lower).all() and (q <= robot.upper).all()


def test_a_command_change_makes_no_jump_in_the_targets(controller: LocomotionController) -> None:
    q = run(
        controller,
        [
            (2.0, LocomotionCommand(0.06, 0.06, 0.0)),
            (2.0, LocomotionCommand(-0.08, 0.08, 0.3)),
            (2.0, LocomotionCommand()),
        ],
    )
    per_tick = np.abs(np.diff(q, axis=0)).max()
    # The servos' 7.5 rad/s rate limit would allow 0.0375 rad per tick; the gait stays under it.
    assert per_tick < 0.0375


def test_stop_ramps_strides_to_zero_and_stands_still(controller: LocomotionController) -> None:
    q = run(controller, [(3.0, LocomotionCommand(0.06, 0.06, 0.1)), (3.0, LocomotionCommand())])
    assert controller.status.applied == LocomotionCommand()
    assert controller.status.activity == 0.0
    np.testing.assert_allclose(q[-1], q[-50], atol=1e-6)  # no motion in the last 0.25 s


def test_out_of_range_commands_are_clipped_to_the_limits(controller: LocomotionController) -> None:
    run(controller, [(5.0, LocomotionCommand(1.0, -1.0, 5.0))])
    lim = controller.limits
    assert controller.status.applied == LocomotionCommand(
        lim.stride_max, lim.stride_min, lim.spine_max
    )


@settings(max_examples=25, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
)
def test_any_command_gives_finite_targets_inside_limits(
    controller: LocomotionController, left: float, right: float, spine: float
) -> None:
    controller.reset()
    cmd = LocomotionCommand(left, right, spine)
    robot = controller.robot
    for k in range(40):
        q = controller.step(k / RATE, cmd)
        assert np.isfinite(q).all()
        assert (q >= robot.lower).all() and (q <= robot.upper).all()
