"""Each procedure, run on the MuJoCo fake driver, recovers the injected truth (real MuJoCo)."""

from __future__ import annotations

import math

import numpy as np

from calibration.procedures.joint_offsets import estimate_joints
from calibration.procedures.mocap_offset import estimate_mocap_offset
from calibration.procedures.turning import fit_turning_model, predict_radius
from simulation.lab_fixtures import run_joints_sim, run_mocap_sim, run_turning_sim

OFFSETS = {"spine_2": 0.05, "LF_yaw": -0.08, "RH_knee": 0.03, "LH_twist": 0.1, "RF_roll": -0.12}
DIRECTIONS = {"RF_twist": -1, "spine_1": -1, "LH_yaw": -1}


def test_joint_offsets_and_directions_are_recovered_within_half_a_degree(robot):
    m = run_joints_sim(robot, OFFSETS, DIRECTIONS, jig_error_rad=math.radians(0.1), seed=3)
    res = estimate_joints(m)
    for name in robot.joint_names:
        cal = res.joints[name]
        assert cal.direction == DIRECTIONS.get(name, 1), name
        assert abs(cal.offset_rad - OFFSETS.get(name, 0.0)) < math.radians(0.5), name


def test_mocap_body_offset_is_recovered_within_5_mm_and_half_a_degree(robot):
    data, mocap = run_mocap_sim(
        robot, (0.03, -0.02, 0.015), math.radians(5.0), seconds=15.0, noise_m=0.0005, seed=2
    )
    res = estimate_mocap_offset(**data)
    u, yaw = mocap.expected_offset()
    assert np.max(np.abs(res.translation - u)) < 0.005
    assert abs(res.yaw_rad - yaw) < math.radians(0.5)


def test_turning_model_predicts_a_held_out_radius_within_10_percent(robot):
    train = [(0.08, 0.03, 0.0), (0.07, 0.04, 0.0), (0.06, 0.06, 0.15), (0.06, 0.06, 0.25)]
    held_out = (0.08, 0.04, 0.1)
    rows = run_turning_sim(robot, [*train, held_out], seconds=20.0, transient_s=4.0)
    model = fit_turning_model(rows[:4])
    measured = rows[4]
    predicted = predict_radius(model, *held_out)
    assert measured.curvature_per_m < 0  # left > right and a positive spine both turn right
    assert abs(predicted - measured.radius_m) / measured.radius_m < 0.10
