"""The robot description compiles, stands on its home keyframe and agrees with robot.yaml."""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hal.robot import RobotDescription, load_robot
from typedconfig import ConfigError


def hinge_joints(model: mujoco.MjModel) -> list[str]:
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i)
        for i in range(model.njnt)
        if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
    ]


def test_scene_and_robot_alone_compile(robot: RobotDescription) -> None:
    scene = robot.load_model(scene=True)
    alone = robot.load_model(scene=False)
    assert scene.nu == alone.nu == 19
    assert scene.ngeom == alone.ngeom + 1  # the floor


def test_timestep_is_the_documented_2_5_ms(robot: RobotDescription) -> None:
    assert robot.load_model().opt.timestep == 0.0025


def test_home_keyframe_steps_two_seconds_without_warnings_and_stands(
    robot: RobotDescription,
) -> None:
    model = robot.load_model()
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    mujoco.mj_resetDataKeyframe(model, data, key)
    heights = []
    for _ in range(int(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        heights.append(data.qpos[2])
    assert data.warning.number.tolist() == [0] * len(data.warning.number)
    assert np.isfinite(data.qpos).all()
    assert min(heights) > 0.10 and max(heights) < 0.14
    assert abs(data.qpos[0]) < 0.01 and abs(data.qpos[1]) < 0.01  # it does not drift away


def test_yaml_joint_names_match_the_mjcf_joints_and_actuators(robot: RobotDescription) -> None:
    model = robot.load_model()
    assert sorted(hinge_joints(model)) == sorted(robot.joint_names)
    actuators = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    assert sorted(actuators) == sorted(robot.joint_names)
    assert len(robot.joint_names) == 19
    assert len(robot.spec.spine) == 3 and len(robot.spec.legs) == 4


def test_yaml_limits_are_applied_to_joints_and_actuators(robot: RobotDescription) -> None:
    model = robot.load_model()
    for name, lo, hi in zip(robot.joint_names, robot.lower, robot.upper, strict=True):
        jnt = model.joint(name)
        assert jnt.limited[0] == 1
        np.testing.assert_allclose(jnt.range, [lo, hi])
        np.testing.assert_allclose(model.actuator(name).ctrlrange, [lo, hi])


def test_home_keyframe_is_inside_the_yaml_limits(robot: RobotDescription) -> None:
    q = robot.home_qpos(robot.load_model())
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)


def copy_description(robot: RobotDescription, dest: Path) -> Path:
    for name in ("model.xml", "scene.xml", "robot.yaml"):
        shutil.copy(robot.directory / name, dest / name)
    return dest / "robot.yaml"


def test_a_renamed_joint_is_a_config_error_naming_both_files(
    robot: RobotDescription, tmp_path: Path
) -> None:
    yaml_path = copy_description(robot, tmp_path)
    yaml_path.write_text(yaml_path.read_text().replace("spine_2", "spine_two"))
    renamed = load_robot(yaml_path)
    # Joints are defined in model.xml, so that is the file named, whichever MJCF was compiled.
    for scene in (True, False):
        with pytest.raises(ConfigError) as info:
            renamed.load_model(scene=scene)
        message = str(info.value)
        assert str(yaml_path) in message
        assert str(tmp_path / "model.xml") in message
        assert "spine_two" in message and "spine_2" in message


def test_the_copied_description_loads_unchanged(robot: RobotDescription, tmp_path: Path) -> None:
    copied = load_robot(copy_description(robot, tmp_path))
    assert copied.joint_names == robot.joint_names
    assert copied.load_model().nu == 19


def test_constraint_islands_are_off_and_walking_is_the_same_bit_for_bit_as_with_them() -> None:
    from simulation.lockstep import LockstepRobot
    from wire.command import LocomotionCommand

    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    states = []
    for islands_on in (False, True):
        with LockstepRobot() as sim:
            model = sim.driver.model
            assert model.opt.disableflags & island  # the description's own setting
            if islands_on:
                model.opt.disableflags &= ~island
            sim.reset()
            # A turning walk: stance changes, contacts made and broken, joints near limits.
            sim.run(LocomotionCommand(0.07, 0.03, 0.1), 2.0)
            data = sim.driver.data
            states.append(np.concatenate((data.qpos, data.qvel, data.qacc_warmstart)))
    assert np.array_equal(states[0], states[1])
