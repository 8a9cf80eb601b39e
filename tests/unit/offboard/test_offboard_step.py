"""The high-level step: fusion -> tracker -> supervisor -> controller, one command per tick."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.rotations import quat_from_yaw
from offboard.config import HighLevelConfig, OffboardConfig
from offboard.controllers import make_controller
from offboard.controllers.base import ControlInput, Controller
from offboard.fusion import PoseFusion
from offboard.mocap.base import MocapSample
from offboard.paths import Path2D
from offboard.step import HighLevelStep, OnboardView
from offboard.supervisor import Supervisor, SupervisorConfig
from offboard.tracker import PathTracker
from wire.command import STOP, CommandLimits, LocomotionCommand
from wire.protocol import Mode

WALK = LocomotionCommand(0.05, 0.05, 0.0)


class Counting(Controller):
    """Walks straight ahead and counts its decisions."""

    def __init__(self, integral: bool | None = None) -> None:
        super().__init__(None, CommandLimits())
        self.calls: list[ControlInput] = []
        self._integral = integral

    @property
    def observation_integral(self) -> bool | None:
        return self._integral

    def act(self, inp: ControlInput) -> LocomotionCommand:
        self.calls.append(inp)
        return WALK


def straight(length: float = 3.0) -> Path2D:
    xs = np.arange(0.0, length + 1e-9, 0.1)
    return Path2D(np.column_stack((xs, np.zeros_like(xs))), start_yaw=0.0)


def hairpin() -> Path2D:
    """2 m along +x, a tight turn, and back along -x 0.1 m beside the way out."""
    out = [(x, 0.0) for x in np.arange(0.0, 2.0 + 1e-9, 0.1)]
    back = [(x, 0.1) for x in np.arange(2.0, -1e-9, -0.1)]
    return Path2D(np.array(out + back), start_yaw=0.0)


def sample(t: float, x: float, y: float = 0.0, yaw: float = 0.0) -> MocapSample:
    return MocapSample("trunk", t, t, np.array([x, y, 0.1]), quat_from_yaw(yaw))


def make(path: Path2D, controller: Controller | None = None, cpp: int = 1, corridor=0.5):
    ctrl = controller if controller is not None else Counting()
    return HighLevelStep(
        path,
        PathTracker(path, HighLevelConfig(), ctrl.observation_integral),
        PoseFusion(),
        Supervisor(SupervisorConfig(corridor_m=corridor)),
        ctrl,
        0.1,
        cpp,
    ), ctrl


def test_without_a_pose_it_commands_stop_for_a_stale_pose() -> None:
    step, ctrl = make(straight())
    res = step.step(0.0, None)
    assert (res.walking, res.command, res.verdict.cause) == (False, STOP, "pose")
    assert ctrl.calls == []


def test_with_a_fresh_pose_the_controllers_decision_is_the_command() -> None:
    step, ctrl = make(straight())
    res = step.step(0.0, sample(0.0, 0.02))
    assert res.walking and res.decided and res.command == WALK
    assert ctrl.calls[0].observation is res.tracking.observation


def test_the_controller_decides_once_per_control_period_and_the_decision_is_resent() -> None:
    step, ctrl = make(straight(), cpp=2)
    results = [step.step(k * 0.05, sample(k * 0.05, 0.01 * k)) for k in range(6)]
    assert [r.decided for r in results] == [True, False] * 3
    assert all(r.command == WALK for r in results)
    assert len(ctrl.calls) == 3


def test_the_corridor_is_judged_near_the_window_not_on_the_nearest_branch() -> None:
    # 0.45 m beside the way out, 0.05 m from the way back: the robot has left the corridor.
    step, _ = make(hairpin(), corridor=0.3)
    res = step.step(0.0, sample(0.0, 0.3, 0.45))
    assert res.cross_track_m == pytest.approx(0.45)
    assert (res.verdict.cause, res.verdict.latched) == ("corridor", True)
    assert not res.walking


def test_an_onboard_estop_holds_stop_until_it_clears() -> None:
    step, _ = make(straight())
    res = step.step(0.0, sample(0.0, 0.0), OnboardView(0.01, Mode.ESTOP))
    assert (res.walking, res.verdict.cause) == (False, "onboard")
    assert step.step(0.1, sample(0.1, 0.0), OnboardView(0.01, Mode.STAND)).walking


def test_a_lost_heartbeat_stops_the_robot() -> None:
    step, _ = make(straight())
    res = step.step(0.0, sample(0.0, 0.0), OnboardView(None))
    assert res.verdict.cause == "heartbeat" and not res.walking


def test_force_stop_sends_stop_even_when_all_is_well() -> None:
    step, _ = make(straight())
    res = step.step(0.0, sample(0.0, 0.0), force_stop=True)
    assert res.verdict.ok and not res.walking and res.command == STOP


def test_reaching_the_end_of_the_path_latches_complete() -> None:
    path = straight(0.5)
    step, _ = make(path)
    res = step.step(0.0, sample(0.0, 0.6))
    assert step.completed
    assert (res.verdict.cause, res.verdict.latched) == ("complete", True)


def test_figures_count_commands_and_stops_by_cause() -> None:
    step, _ = make(straight())
    step.step(0.0, None)
    step.step(0.1, sample(0.1, 0.0))
    step.step(0.2, sample(0.2, 0.01))
    f = step.figures()
    assert (f["commands_walk"], f["commands_stop"]) == (2, 1)
    assert f["stops_by_cause"] == {"pose": 1}
    assert f["fusion"]["accepted"] == 2
    assert f["supervisor"]["cause"] == "ok"


def test_reset_starts_the_run_over() -> None:
    step, _ = make(straight(0.5))
    step.step(0.0, sample(0.0, 0.6))
    step.reset()
    assert not step.completed and step.figures()["commands_stop"] == 0
    assert step.step(1.0, sample(1.0, 0.0)).walking


@pytest.mark.parametrize("wants", [True, False])
def test_the_observation_follows_what_the_controller_declares(wants: bool) -> None:
    cfg = OffboardConfig()
    step = HighLevelStep.from_config(straight(), Counting(wants), cfg)
    res = step.step(0.0, sample(0.0, 0.0))
    assert res.tracking.observation.shape == (2 * cfg.highlevel.window.n + 2 * wants,)


finite = st.floats(-50.0, 50.0)
anything = st.sampled_from([np.nan, np.inf, -np.inf])


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(finite, anything), st.one_of(finite, anything), anything, st.booleans()
        ),
        min_size=1,
        max_size=12,
    ),
    st.sampled_from([None, *Mode]),
    st.booleans(),
    st.one_of(st.none(), st.floats(0.0, 2.0)),
)
def test_whatever_arrives_the_command_is_stop_or_inside_the_limits(samples, mode, armed, hb_age):
    limits = CommandLimits()
    step, _ = make(straight(), make_controller("pi", None, limits), cpp=2)
    onboard = OnboardView(hb_age, mode, armed)
    for k, (x, y, yaw, tracked) in enumerate(samples):
        t = 0.05 * k
        with np.errstate(invalid="ignore"):  # a non-finite yaw gives a NaN quaternion
            q = np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])
        s = MocapSample("trunk", t, t, np.array([x, y, 0.1]), q, tracked)
        res = step.step(t, s, onboard)
        if res.walking:
            assert res.verdict.ok and limits.contains(res.command)
        else:
            assert res.command == STOP
