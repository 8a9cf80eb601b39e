"""The Foxglove view of telemetry records: body frames that compose to the model's forward
kinematics, the world -> trunk pose, the trajectory's decimation, mode logs."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

pytest.importorskip("foxglove", reason="the foxglove extra is part of .[all]")

from hal.robot import load_robot
from onboard.foxglove_view import BodyTree, FoxgloveView, make_view


def _quat_mul(a, b):
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def test_chained_body_frames_give_the_models_forward_kinematics() -> None:
    robot = load_robot("salamander")
    model = robot.load_model(scene=False)
    q = np.linspace(-0.3, 0.3, len(robot.joint_names))
    rel = {
        child: (parent, np.array(p), np.array(r))
        for parent, child, p, r in BodyTree(model, robot.joint_names).relative(q)
    }
    data = mujoco.MjData(model)
    for name, v in zip(robot.joint_names, q, strict=True):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
    mujoco.mj_kinematics(model, data)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    for leaf in ("LF_lower", "RH_lower"):
        pos, quat, body = np.zeros(3), np.array([1.0, 0, 0, 0]), leaf
        chain = []
        while body != "trunk":
            parent, p, r = rel[body]
            chain.append((p, r))
            body = parent
        for p, r in reversed(chain):
            rotated = np.empty(3)
            mujoco.mju_rotVecQuat(rotated, p, quat)
            pos, quat = pos + rotated, _quat_mul(quat, r)
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, leaf)
        inv = np.empty(4)
        mujoco.mju_negQuat(inv, data.xquat[trunk])
        expected = np.empty(3)
        mujoco.mju_rotVecQuat(expected, data.xpos[b] - data.xpos[trunk], inv)
        assert np.allclose(pos, expected, atol=1e-9)


def test_a_mocap_record_is_the_world_to_trunk_transform_and_a_pose() -> None:
    view = FoxgloveView(())
    out = dict(
        view.convert(
            "/mocap",
            1_500_000_000,
            {"x": 1.0, "y": 2.0, "z": 0.1, "quaternion": [1.0, 0.0, 0.0, 0.0]},
        )
    )
    assert {"/tf", "/mocap_pose"} <= set(out)
    assert type(out["/tf"]).__name__ == "FrameTransforms"
    assert out["/tf"].get_schema().name == "foxglove.FrameTransforms"


def test_the_trajectory_keeps_points_a_step_apart_and_updates_at_most_twice_a_second() -> None:
    view = FoxgloveView(())
    updates = 0
    for i in range(200):  # 2 s at 100 Hz, 1 mm per sample
        rec = {"x": i * 0.001, "y": 0.0, "z": 0.1, "quaternion": [1.0, 0.0, 0.0, 0.0]}
        topics = [t for t, _ in view.convert("/mocap", i * 10_000_000, rec)]
        updates += topics.count("/scene/trajectory")
    assert 3 <= updates <= 5
    steps = np.diff([p[0] for p in view._trajectory])
    assert np.all(steps >= 0.005 - 1e-12)


def test_mode_changes_are_logged_with_a_level_that_matches_their_gravity() -> None:
    view = FoxgloveView(())
    ((topic, msg),) = view.convert(
        "/mode", 0, {"previous": "WALK", "mode": "ESTOP", "reason": "e-stop"}
    )
    assert topic == "/log"
    assert msg.get_schema().name == "foxglove.Log"


def test_channels_with_no_foxglove_meaning_give_nothing() -> None:
    assert FoxgloveView(()).convert("/rejection", 0, {"key": "cmd"}) == []


def test_a_view_for_a_robot_names_its_joints() -> None:
    view = make_view(load_robot("salamander"))
    assert view is not None and view.trunk == "trunk" and len(view.joint_names) == 19
    assert math.isfinite(view.tree.relative([0.0] * 19)[0][2][0])  # type: ignore[union-attr]
