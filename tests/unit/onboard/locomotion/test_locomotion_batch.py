"""ControllerBatch: one call over several robots gives each robot's own controller's targets."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.locomotion import kernel
from onboard.locomotion.batch import ControllerBatch
from onboard.locomotion.controller import LocomotionController
from wire.command import LocomotionCommand

KERNELS = ["python", *(["compiled"] if kernel.AVAILABLE else [])]
COMMANDS = (
    LocomotionCommand(0.06, 0.06, 0.0),
    LocomotionCommand(0.02, 0.07, 0.1),
    LocomotionCommand(0.3, -0.3, 0.9),  # beyond the limits: clipped
)


@pytest.mark.parametrize("which", KERNELS)
def test_batched_ticks_equal_each_controller_ticking_alone(robot, which):
    alone = [LocomotionController(robot, kernel=which) for _ in COMMANDS]
    batched = [LocomotionController(robot, kernel=which) for _ in COMMANDS]
    batch = ControllerBatch(batched)
    n = len(COMMANDS)
    for k in range(300):
        times = [k * 0.005 + 0.001 * r for r in range(n)]  # robots at different times
        want = np.array([c.step(t, cmd) for c, t, cmd in zip(alone, times, COMMANDS, strict=True)])
        got = np.concatenate(
            [
                batch.step(0, 1, times[:1], COMMANDS[:1]).copy(),
                batch.step(1, n, times[1:], COMMANDS[1:]).copy(),
            ]
        )
        np.testing.assert_array_equal(got, want)
    for a, b in zip(alone, batched, strict=True):
        np.testing.assert_array_equal(a.status.stance, b.status.stance)
        assert a.status.applied == b.status.applied


@pytest.mark.parametrize("which", KERNELS)
def test_a_batched_controller_resets_and_steps_on_its_own(robot, which):
    ref, member = (
        LocomotionController(robot, kernel=which),
        LocomotionController(robot, kernel=which),
    )
    batch = ControllerBatch([member, LocomotionController(robot, kernel=which)])
    cmd = COMMANDS[0]
    for k in range(50):
        batch.step(0, 2, [k * 0.005] * 2, [cmd, cmd])
    member.reset()
    for k in range(50):
        np.testing.assert_array_equal(member.step(k * 0.005, cmd), ref.step(k * 0.005, cmd))


def test_controllers_with_different_tick_kernels_cannot_share_a_batch(robot):
    with pytest.raises(ValueError, match="share a tick kernel"):
        ControllerBatch(
            [
                LocomotionController(robot, kernel="python"),
                LocomotionController(robot, kernel="compiled"),
            ]
        )


def test_an_empty_batch_is_refused():
    with pytest.raises(ValueError, match="at least one controller"):
        ControllerBatch([])
