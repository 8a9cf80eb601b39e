"""Controllers behind one interface: registry, limits for any finite input, closed-loop signs."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from offboard.controllers import (
    ControlInput,
    Controller,
    UnknownControllerError,
    controller_class,
    controller_names,
    make_controller,
    register_controller,
)
from offboard.controllers.base import differential_command
from offboard.controllers.pi import PIConfig
from offboard.controllers.pure_pursuit import PurePursuitConfig
from offboard.controllers.pursuit_integral import STEP_MAX_M, PursuitIntegralConfig
from offboard.geometry import Pose2D
from offboard.observation import ObservationBuilder
from offboard.path_manager import PathManager
from offboard.paths import PATH_NAMES, Path2D, PathConfig, make_path, resample
from wire.command import CommandLimits, LocomotionCommand

CONTROLLERS = ("pi", "pure-pursuit", "pure-pursuit-integral")
TRACK_WIDTH = 0.47  # m, of the toy model below
STEP_RATE = 1.0  # strides per second: 0.06 m strides walk at 0.06 m/s


def _input(path, pose, index, t=0.0, dt=0.1):
    manager = PathManager(path)
    window = manager.window_robot(pose)
    return ControlInput(t, pose, window, np.zeros(10, np.float32), path, index, dt)


# --- registry ------------------------------------------------------------------------------------


def test_registry_names_pi_and_pure_pursuit():
    assert {"pi", "pure-pursuit"} <= set(controller_names())


@pytest.mark.parametrize("name", CONTROLLERS)
def test_registry_builds_controllers_with_their_config_class(name):
    ctrl = make_controller(name)
    assert isinstance(ctrl, Controller)
    assert isinstance(ctrl.cfg, controller_class(name).config_class)


def test_unknown_controller_lists_the_registered_names():
    with pytest.raises(UnknownControllerError, match=r"known controllers: .*pi.*pure-pursuit"):
        make_controller("mpc")


def test_registered_controller_is_built_with_cfg_and_limits():
    class Stop(Controller):
        def act(self, inp):
            return LocomotionCommand()

    register_controller("test-stop", Stop)
    limits = CommandLimits(stride_max=0.05)
    ctrl = make_controller("test-stop", None, limits)
    assert ctrl.limits is limits
    assert ctrl.act(None).is_stop


# --- limits --------------------------------------------------------------------------------------


finite = st.floats(allow_nan=False, allow_infinity=False)
coordinate = st.floats(-1e6, 1e6, allow_nan=False)


@st.composite
def paths(draw):
    if draw(st.booleans()):
        name = draw(st.sampled_from(PATH_NAMES))
        params = PathConfig(
            sine_amplitude=draw(st.floats(0.0, 2.0)),
            circle_radius=draw(st.floats(0.1, 3.0)),
            figure8_radius=draw(st.floats(0.1, 3.0)),
        )
        return make_path(name, draw(st.sampled_from([0.05, 0.1, 0.3])), params)
    pts = draw(
        st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=2, max_size=8)
        .filter(lambda p: all(math.dist(a, b) > 1e-3 for a, b in itertools.pairwise(p)))
        # Longer than the coarsest spacing, so resampling keeps at least two points.
        .filter(lambda p: sum(math.dist(a, b) for a, b in itertools.pairwise(p)) > 0.5)
    )
    return Path2D(resample(np.array(pts), draw(st.sampled_from([0.05, 0.1, 0.5]))))


limits_strategy = st.builds(
    CommandLimits,
    stride_min=st.floats(-0.2, 0.0),
    stride_max=st.floats(0.0, 0.2),
    spine_max=st.floats(0.0, 0.6),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(CONTROLLERS),
    path=paths(),
    x=coordinate,
    y=coordinate,
    yaw=finite,
    index=st.integers(-5, 500),
    dt=finite,
    limits=limits_strategy,
    steps=st.integers(1, 5),
)
def test_controllers_always_return_finite_commands_inside_their_limits(
    name, path, x, y, yaw, index, dt, limits, steps
):
    ctrl = make_controller(name, None, limits)
    inp = _input(path, Pose2D(x, y, yaw), index, dt=dt)
    for _ in range(steps):  # repeated steps exercise the PI integral too
        cmd = ctrl.act(inp)
        assert limits.contains(cmd), cmd


@settings(max_examples=100, deadline=None)
@given(
    path=paths(),
    x=st.floats(-1e300, 1e300),
    y=st.floats(-1e300, 1e300),
    yaw=finite,
    gains=st.tuples(st.floats(0, 100), st.floats(0, 100), st.floats(0, 100)),
)
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow at 1e300 m is expected
def test_pi_with_any_gains_and_huge_poses_stays_inside_limits(path, x, y, yaw, gains):
    kp, ki, kh = gains
    limits = CommandLimits()
    ctrl = make_controller("pi", PIConfig(kp=kp, ki=ki, kh=kh), limits)
    for _ in range(3):
        assert limits.contains(ctrl.act(_input(path, Pose2D(x, y, yaw), 0, dt=1.0)))


@settings(max_examples=100, deadline=None)
@given(
    path=paths(),
    x=st.floats(-1e300, 1e300),
    y=st.floats(-1e300, 1e300),
    yaw=finite,
    lookahead=st.floats(0.01, 10.0),
    gains=st.tuples(st.floats(0, 1), st.floats(-10, 10), st.floats(0, 100)),
)
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_pure_pursuit_with_any_gains_and_huge_poses_stays_inside_limits(
    path, x, y, yaw, lookahead, gains
):
    sk, pk, slowdown = gains
    cfg = PurePursuitConfig(
        lookahead=lookahead, stride_per_curvature=sk, spine_per_curvature=pk, slowdown=slowdown
    )
    limits = CommandLimits()
    cmd = make_controller("pure-pursuit", cfg, limits).act(_input(path, Pose2D(x, y, yaw), 0))
    assert limits.contains(cmd)


@given(base=finite, turn=finite, spine=finite, limits=limits_strategy)
def test_differential_command_is_inside_limits(base, turn, spine, limits):
    assert limits.contains(differential_command(base, turn, spine, limits))


def test_differential_command_keeps_the_turn_by_shifting_both_strides():
    cmd = differential_command(0.06, 0.04, 0.0, CommandLimits(stride_max=0.07))
    assert cmd.right == pytest.approx(0.07)
    assert cmd.right - cmd.left == pytest.approx(0.04)


# --- sign conventions and closed loop on a kinematic model ---------------------------------------


def _step_model(pose, cmd, dt, turn_scale=1.0):
    """Differential-drive model of the walking robot: right > left turns left (spine ignored);
    it turns ``turn_scale`` times what the model says."""
    v = STEP_RATE * 0.5 * (cmd.left + cmd.right)
    omega = turn_scale * STEP_RATE * (cmd.right - cmd.left) / TRACK_WIDTH
    x, y, yaw = pose.x, pose.y, pose.yaw
    sub = 10
    for _ in range(sub):
        x += v * math.cos(yaw) * dt / sub
        y += v * math.sin(yaw) * dt / sub
        yaw += omega * dt / sub
    return Pose2D(x, y, yaw)


def _closed_loop(
    name, path, start, seconds=150.0, dt=0.1, turn_bias=0.0, turn_scale=1.0, cfg=None, arcs=None
):
    manager = PathManager(path)
    obs = ObservationBuilder()
    ctrl = make_controller(name, cfg)
    ctrl.reset()
    pose, t, errors = start, 0.0, []
    while t < seconds and not manager.completed:
        advanced = manager.update(pose)
        window = manager.window_robot(pose)
        inp = ControlInput(t, pose, window, obs.build(window, advanced), path, manager.index, dt)
        cmd = ctrl.act(inp)
        # A robot that turns left by itself: its right stride walks turn_bias (m) longer.
        cmd = LocomotionCommand(cmd.left, cmd.right + turn_bias, cmd.spine)
        pose = _step_model(pose, cmd, dt, turn_scale)
        errors.append(path.cross_track((pose.x, pose.y)))
        if arcs is not None:
            arcs.append(path.project(np.array((pose.x, pose.y))).s)
        t += dt
    return manager.completed, np.array(errors)


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("offset", [0.2, -0.2])
def test_controller_converges_to_a_straight_path_from_a_lateral_offset(name, offset):
    path = make_path("straight", params=PathConfig(straight_length=6.0))
    completed, errors = _closed_loop(name, path, Pose2D(0.0, offset, 0.0))
    assert completed
    assert abs(errors[-1]) < 0.02
    assert np.all(np.sign(errors[:20]) == np.sign(offset))  # approaches from its own side
    assert np.abs(errors).max() <= abs(offset) + 0.01  # no overshoot beyond the start


@pytest.mark.parametrize("name", CONTROLLERS)
def test_controller_recovers_from_a_heading_error(name):
    path = make_path("straight", params=PathConfig(straight_length=6.0))
    completed, errors = _closed_loop(name, path, Pose2D(0.0, 0.0, 0.4))
    assert completed
    assert abs(errors[-1]) < 0.02


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.parametrize("spec", ["sine", "circle", "figure-8"])
def test_controller_follows_curved_paths_in_the_kinematic_model(name, spec):
    completed, errors = _closed_loop(name, make_path(spec), Pose2D(0.0, 0.0, 0.0), seconds=400.0)
    assert completed
    assert np.sqrt(np.mean(errors**2)) < 0.10


@pytest.mark.parametrize("name", CONTROLLERS)
def test_robot_left_of_the_path_is_steered_right(name):
    path = make_path("straight")
    cmd = make_controller(name).act(_input(path, Pose2D(0.5, 0.2, 0.0), 6))
    assert cmd.left > cmd.right  # the paper: l_left > l_right turns right


@pytest.mark.parametrize(
    ("name", "cfg"),
    [
        ("pi", PIConfig(spine_gain=-5.0)),
        ("pure-pursuit", PurePursuitConfig(spine_per_curvature=-0.1)),
    ],
)
def test_spine_offset_follows_the_turn_times_the_configured_gain(name, cfg):
    # Turning right (u < 0) with a negative gain: phi > 0, which turns this robot right.
    path = make_path("straight")
    cmd = make_controller(name, cfg).act(_input(path, Pose2D(0.5, 0.2, 0.0), 6))
    assert cmd.spine > 0.0


@pytest.mark.parametrize("name", CONTROLLERS)
def test_spine_offset_is_off_by_default(name):
    path = make_path("straight")
    cmd = make_controller(name).act(_input(path, Pose2D(0.5, 0.2, 0.0), 6))
    assert cmd.spine == 0.0


@pytest.mark.parametrize("name", CONTROLLERS)
def test_robot_on_the_path_walks_straight_at_the_base_stride(name):
    path = make_path("straight")
    cmd = make_controller(name).act(_input(path, Pose2D(0.5, 0.0, 0.0), 6))
    assert cmd.left == pytest.approx(0.06)
    assert cmd.right == pytest.approx(0.06)
    assert cmd.spine == pytest.approx(0.0)


def test_pi_integral_accumulates_and_resets():
    path = make_path("straight")
    ctrl = make_controller("pi")
    inp = _input(path, Pose2D(0.5, 0.01, 0.0), 6, dt=0.5)
    ctrl.act(inp)
    ctrl.act(inp)
    assert ctrl.integral == pytest.approx(0.01)
    ctrl.reset()
    assert ctrl.integral == 0.0


def test_pi_integral_is_bounded():
    path = make_path("straight")
    ctrl = make_controller("pi", PIConfig(integral_max=0.05, kp=0.0, kh=0.0, ki=0.01))
    for _ in range(100):
        ctrl.act(_input(path, Pose2D(0.5, 0.3, 0.0), 6, dt=1.0))
    assert ctrl.integral == pytest.approx(0.05)


def test_pi_integral_freezes_while_the_turn_saturates():
    path = make_path("straight")
    ctrl = make_controller("pi", PIConfig(kp=1.0, turn_max=0.04))  # 0.3 m -> u = -0.3: saturated
    ctrl.act(_input(path, Pose2D(0.5, 0.3, 0.0), 6, dt=1.0))
    assert ctrl.integral == 0.0


def test_pure_pursuit_curvature_matches_the_arc_formula():
    # On a straight path 0.1 m to the right, L = 0.3 ahead along the path:
    # look-ahead point (0.3, -0.1) in the robot frame -> kappa = 2 * -0.1 / (0.09 + 0.01) = -2.
    path = make_path("straight")
    ctrl = make_controller("pure-pursuit", PurePursuitConfig(lookahead=0.3))
    assert ctrl.curvature(_input(path, Pose2D(1.0, 0.1, 0.0), 11)) == pytest.approx(-2.0)


def test_pure_pursuit_slows_down_on_sharp_curvature():
    path = make_path("straight")
    cfg = PurePursuitConfig(slowdown=1.0, stride_per_curvature=0.0)
    cmd = make_controller("pure-pursuit", cfg).act(_input(path, Pose2D(1.0, 0.1, 0.0), 11))
    assert cmd.left == pytest.approx(0.06 / 3.0)  # |kappa| = 2


def test_pure_pursuit_turns_towards_a_look_ahead_point_behind():
    path = make_path("straight")
    cmd = make_controller("pure-pursuit").act(_input(path, Pose2D(1.0, 0.05, math.pi), 11))
    assert cmd.left != cmd.right


# --- pure pursuit with integral action ------------------------------------------------------------


def test_pursuit_integral_removes_the_steady_offset_of_a_turn_bias():
    path = make_path("straight", params=PathConfig(straight_length=8.0))
    start = Pose2D(0.0, 0.0, 0.0)
    _, plain = _closed_loop("pure-pursuit", path, start, turn_bias=0.004)
    _, integral = _closed_loop("pure-pursuit-integral", path, start, turn_bias=0.004)
    assert plain[-20:].mean() > 0.005  # pure pursuit alone holds the bias left of the path
    assert abs(integral[-20:].mean()) < 0.2 * plain[-20:].mean()


def test_pursuit_integral_sums_the_error_over_the_distance_walked():
    path = make_path("straight")
    ctrl = make_controller("pure-pursuit-integral")
    ctrl.act(_input(path, Pose2D(0.50, 0.02, 0.0), 6))
    ctrl.act(_input(path, Pose2D(0.51, 0.02, 0.0), 6))
    assert ctrl.integral == pytest.approx(0.02 * 0.01)
    ctrl.act(_input(path, Pose2D(0.51, 0.02, 0.0), 6))  # standing: no distance, no sum
    assert ctrl.integral == pytest.approx(0.02 * 0.01)
    ctrl.reset()
    assert ctrl.integral == 0.0


def test_pursuit_integral_turns_against_the_summed_error():
    path = make_path("straight")
    ctrl = make_controller("pure-pursuit-integral", PursuitIntegralConfig(lookahead=0.3))
    on_path = _input(path, Pose2D(0.5, 0.0, 0.0), 6)
    ctrl.act(_input(path, Pose2D(0.40, 0.05, 0.0), 6))
    ctrl.act(_input(path, Pose2D(0.45, 0.05, 0.0), 6))  # summed left of the path
    cmd = ctrl.act(on_path)
    assert cmd.left > cmd.right  # back on the path, the integral still steers right


def test_pursuit_integral_ignores_errors_outside_its_band_and_jumps_of_progress():
    path = make_path("straight")
    ctrl = make_controller("pure-pursuit-integral", PursuitIntegralConfig(integral_band=0.1))
    ctrl.act(_input(path, Pose2D(0.50, 0.2, 0.0), 6))
    ctrl.act(_input(path, Pose2D(0.51, 0.2, 0.0), 6))  # 0.2 m off: outside the band
    assert ctrl.integral == 0.0
    ctrl.act(_input(path, Pose2D(0.51 + 2 * STEP_MAX_M, 0.05, 0.0), 6))  # a jump, not walking
    assert ctrl.integral == 0.0


def test_pursuit_integral_is_bounded_by_its_curvature():
    path = make_path("straight", params=PathConfig(straight_length=6.0))
    cfg = PursuitIntegralConfig(integral_gain=50.0, integral_curvature_max=0.5)
    ctrl = make_controller("pure-pursuit-integral", cfg)
    for k in range(200):
        ctrl.act(_input(path, Pose2D(0.1 + 0.01 * k, 0.08, 0.0), 1 + k // 10))
    assert ctrl.integral == pytest.approx(0.5 / 50.0)


def test_chord_curvature_is_the_curvature_of_a_circle_and_zero_on_a_line():
    from offboard.controllers.pursuit_integral import chord_curvature

    circle = make_path("circle", params=PathConfig(circle_radius=1.0))
    for s in (1.0, 2.03, 4.5):
        assert chord_curvature(circle, s, 0.3) == pytest.approx((1.0, 1.0), rel=0.1)
    assert chord_curvature(make_path("straight"), 1.0, 0.3) == pytest.approx((0.0, 0.0))


@pytest.mark.parametrize(("spec", "s", "sums"), [("circle", 2.0, True), ("sine", 0.6, False)])
def test_pursuit_integral_sums_on_a_steady_curve_and_not_where_the_curvature_changes(spec, s, sums):
    ctrl = make_controller("pure-pursuit-integral", PursuitIntegralConfig())
    _walk_beside(ctrl, make_path(spec), s, 0.02, 3)
    assert (ctrl.integral != 0.0) is sums


# --- the turning gain of pure pursuit with integral action ---------------------------------------


def _beside(path, s, left_m):
    """The pose ``left_m`` left of ``path`` at arc length ``s``, heading along it, and its index."""
    proj = path.project(path.point_at(s))
    x, y = proj.point
    h = proj.heading
    return Pose2D(x - left_m * math.sin(h), y + left_m * math.cos(h), h), proj.segment


def _walk_beside(ctrl, path, s0, left_m, steps, ds=0.01):
    cmd = None
    for k in range(steps):
        pose, index = _beside(path, s0 + ds * k, left_m)
        cmd = ctrl.act(_input(path, pose, index))
    return cmd


def test_turning_gain_does_not_move_on_a_straight_line():
    ctrl = make_controller("pure-pursuit-integral")
    _walk_beside(ctrl, make_path("straight"), 0.5, 0.03, 10)
    assert ctrl.integral != 0.0  # the integral sums the offset
    assert ctrl.turning_gain == 0.0  # no curvature: nothing to adapt


@pytest.mark.parametrize("spec", ["sine", "circle", "figure-8"])
def test_turning_gain_stays_zero_on_a_path_followed_exactly(spec):
    ctrl = make_controller("pure-pursuit-integral")
    _walk_beside(ctrl, make_path(spec), 0.3, 0.0, 100)
    assert ctrl.turning_gain == pytest.approx(0.0, abs=1e-12)


def test_turning_gain_grows_outside_a_bend_and_turns_into_it():
    path = make_path("circle", params=PathConfig(circle_radius=1.0))  # a left turn
    ctrl = make_controller("pure-pursuit-integral")
    fixed = make_controller("pure-pursuit-integral", PursuitIntegralConfig(adaptation_gain=0.0))
    outside = -0.03  # right of a left bend: the turn fell short
    cmd = _walk_beside(ctrl, path, 1.0, outside, 10)
    ref = _walk_beside(fixed, path, 1.0, outside, 10)
    assert ctrl.turning_gain > 0.0
    assert cmd.right - cmd.left > ref.right - ref.left  # turns further left than without it


def test_turning_gain_is_bounded_and_cleared_by_reset():
    path = make_path("circle", params=PathConfig(circle_radius=1.0))
    ctrl = make_controller("pure-pursuit-integral", PursuitIntegralConfig(adaptation_max=0.2))
    _walk_beside(ctrl, path, 0.5, -0.05, 300)
    assert ctrl.turning_gain == pytest.approx(0.2)
    ctrl.reset()
    assert ctrl.turning_gain == 0.0


def test_turning_gain_removes_the_part_of_the_error_that_follows_the_curvature():
    # A robot that turns 0.7 of what it is told falls outside every bend of the sine: its error
    # follows the path's curvature. The gain adapts until the error no longer does.
    from offboard.controllers.pursuit_integral import chord_curvature

    path = make_path("sine")
    slope, rms = {}, {}
    for gain in (0.0, 30.0):
        cfg = PursuitIntegralConfig(adaptation_gain=gain)
        arcs = []
        completed, errors = _closed_loop(
            "pure-pursuit-integral", path, path.start_pose, turn_scale=0.7, cfg=cfg, arcs=arcs
        )
        assert completed
        half = len(errors) // 2  # once the gain has adapted
        kappa = np.array([sum(chord_curvature(path, s, cfg.lookahead)) / 2 for s in arcs[half:]])
        slope[gain] = np.polyfit(kappa, errors[half:], 1)[0]
        rms[gain] = float(np.sqrt(np.mean(errors[half:] ** 2)))
    assert slope[0.0] < -0.005  # m per 1/m: outside the bends
    assert abs(slope[30.0]) < 0.2 * abs(slope[0.0])
    assert rms[30.0] < rms[0.0]


@settings(max_examples=60, deadline=None)
@given(
    spec=st.sampled_from(["sine", "circle", "figure-8"]),
    offsets=st.lists(st.floats(-0.2, 0.2), min_size=1, max_size=60),
    bound=st.floats(0.0, 2.0),
)
def test_turning_gain_stays_within_its_bound_whatever_the_errors(spec, offsets, bound):
    path = make_path(spec)
    ctrl = make_controller("pure-pursuit-integral", PursuitIntegralConfig(adaptation_max=bound))
    for k, left in enumerate(offsets):
        pose, index = _beside(path, 0.3 + 0.02 * k, left)
        ctrl.act(_input(path, pose, index))
        assert abs(ctrl.turning_gain) <= bound
