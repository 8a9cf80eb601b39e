"""The path tracker's float arithmetic equals the array form of eq. 2-5 and eq. 7 on any pose."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.types import Pose2D
from offboard.config import load_offboard_config
from offboard.geometry import world_to_robot
from offboard.observation import ObservationBuilder
from offboard.paths import make_path
from offboard.reward import Reward
from offboard.tracker import PathTracker

CFG = load_offboard_config().highlevel
PATH = make_path("sine", CFG.path.spacing, CFG.path)

poses = st.lists(
    st.tuples(
        st.floats(-0.5, 6.0),
        st.floats(-0.8, 0.8),
        st.floats(-3.2, 3.2),
    ),
    min_size=1,
    max_size=40,
)


@settings(max_examples=60, deadline=None)
@given(poses, st.booleans())
def test_tracker_steps_equal_the_array_form_of_window_observation_and_reward(seq, integral):
    tracker = PathTracker(PATH, CFG, integral=integral)
    reference = ObservationBuilder(tracker.observation.cfg, CFG.window.n)
    reward = Reward(CFG.reward, CFG.window.n)
    for x, y, yaw in seq:
        pose = Pose2D(x, y, yaw)
        step = tracker.step(pose)
        window = world_to_robot(pose, tracker.manager.window_world())
        np.testing.assert_allclose(step.window_robot, window, rtol=0, atol=1e-12)
        want = reference.build(step.window_robot, step.advanced)
        np.testing.assert_array_equal(step.observation, want)
        assert step.reward == reward(step.window_robot)


@settings(max_examples=40, deadline=None)
@given(poses)
def test_each_step_carries_the_pose_s_cross_track_on_the_segments_around_its_window(seq):
    tracker = PathTracker(PATH, CFG, integral=False)
    for x, y, yaw in seq:
        step = tracker.step(Pose2D(x, y, yaw))
        assert step.cross_track == PATH.project_near((x, y), step.index).cross_track
