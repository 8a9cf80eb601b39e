"""Simulated lab fixtures for the calibration procedures: a stand, a jig and an observer.

They act on a ``MujocoDriver`` the way the lab acts on the robot: the stand holds the trunk in
the air, the jig puts the joints at a pose (true angles) with torque off, and the observer reports
true joint angles, which the servos (with injected offsets/directions) do not.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: trunk height on the stand (m): the feet hang free
STAND_HEIGHT = 0.35


class SimStand:
    """Holds the trunk of a simulated robot still in the air after every control period."""

    def __init__(
        self, driver: Any, height: float = STAND_HEIGHT, jig_error_rad: float = 0.0, seed: int = 0
    ) -> None:
        import mujoco

        self.driver = driver
        model = driver.model
        body = driver.sim.trunk_body
        jnt = int(model.body_jntadr[body])
        if jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError("the trunk has no free joint; the simulated stand cannot hold it")
        self._qadr = int(model.jnt_qposadr[jnt])
        self._vadr = int(model.jnt_dofadr[jnt])
        self._pose = np.array([0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0])
        #: how far (RMS) the jig misplaces each joint: a real jig is not exact either
        self.jig_error_rad = float(jig_error_rad)
        self._rng = np.random.default_rng(seed)
        driver.step_hook = self._hold

    def _hold(self, model: Any, data: Any) -> None:
        data.qpos[self._qadr : self._qadr + 7] = self._pose
        data.qvel[self._vadr : self._vadr + 6] = 0.0

    def place(self, true_angles: np.ndarray) -> None:
        """The operator's jig: set the true joint angles, at rest, on the stand."""
        import mujoco

        d = self.driver
        with d.locked():
            data = d.data
            self._hold(d.model, data)
            error = self._rng.normal(0.0, self.jig_error_rad, len(true_angles))
            data.qpos[d.sim.qpos_adr] = np.asarray(true_angles, dtype=float) + error
            data.qvel[d.sim.dof_adr] = 0.0
            mujoco.mj_forward(d.model, data)

    def observe(self, joint: int) -> float:
        """The external observer: the true angle of joint ``joint`` (rad)."""
        with self.driver.locked():
            return float(self.driver.sim.positions()[joint])

    def hold_targets(self, targets: np.ndarray, seconds: float) -> None:
        """Write servo targets each period for ``seconds`` (lockstep: each write is one period)."""
        d = self.driver
        for _ in range(max(1, round(seconds / d.period))):
            d.write_targets(targets)


def run_joints_sim(
    robot: Any,
    offsets: dict[str, float],
    directions: dict[str, int],
    jig_error_rad: float = 0.0,
    step_rad: float = 0.15,
    seed: int = 0,
) -> Any:
    """Joint procedure on a MujocoDriver with injected miscalibration; returns the measurement."""
    from calibration.procedures.joint_offsets import measure_joints
    from hal.drivers.mujoco import MujocoDriver

    driver = MujocoDriver(robot, 0.005, joint_offsets=offsets, joint_directions=directions)
    driver.open()
    try:
        stand = SimStand(driver, jig_error_rad=jig_error_rad, seed=seed)
        reference = robot.home_qpos(driver.model)
        return measure_joints(
            driver,
            lambda: stand.place(reference),
            stand.observe,
            reference,
            stand.hold_targets,
            step_rad=step_rad,
        )
    finally:
        driver.close()


def run_mocap_sim(
    robot: Any,
    body_translation: tuple[float, float, float],
    body_yaw_rad: float,
    seconds: float = 15.0,
    noise_m: float = 0.0005,
    seed: int = 0,
) -> tuple[Any, Any]:
    """Reference + straight walk on the simulated robot seen by a simulated mocap body.

    Returns (recorded data as keyword arguments of ``estimate_mocap_offset``, the SimMocap).
    """
    from calibration.procedures.mocap_offset import SimMocap, record_reference, record_walk
    from onboard.locomotion.config import load_locomotion_config
    from simulation.lockstep import LockstepRobot
    from wire.command import STOP, LocomotionCommand

    cfg = load_locomotion_config(robot)
    with LockstepRobot(robot, 200.0, cfg) as sim:
        sim.reset()
        mocap = SimMocap(sim.trunk_pose, body_translation, body_yaw_rad, noise_m, seed=seed)
        sim.run(STOP, 0.5)
        rp, rq, rm = record_reference(
            lambda: sim.run(STOP, 0.02), mocap.body_pose, mocap.marker, 20
        )
        stride = cfg.default_stride_m
        cmd = LocomotionCommand(stride, stride, 0.0)
        t, p, q = record_walk(lambda: sim.tick(cmd), mocap.body_pose, seconds, sim.period)
    data = dict(
        t=t,
        body_pos=p,
        body_quat=q,
        ref_body_pos=rp,
        ref_body_quat=rq,
        ref_marker_pos=rm,
        gait_period_s=1.0 / cfg.gait.frequency_hz,
    )
    return data, mocap


def run_turning_sim(
    robot: Any,
    commands: list[tuple[float, float, float]],
    seconds: float = 25.0,
    transient_s: float = 5.0,
    step_hook: Any | None = None,
) -> list[Any]:
    """Walk each (left, right, spine) command from the home pose and measure its turn
    (``step_hook``: the simulated driver's, e.g. a progress display)."""
    from calibration.procedures.turning import measure_turn, walk_turn
    from onboard.locomotion.config import load_locomotion_config
    from simulation.lockstep import LockstepRobot
    from wire.command import LocomotionCommand

    cfg = load_locomotion_config(robot)
    rows = []
    hook = {} if step_hook is None else {"step_hook": step_hook}
    with LockstepRobot(robot, 200.0, cfg, **hook) as sim:

        def pose() -> tuple[float, np.ndarray, float]:
            p = sim.trunk_pose()
            return p.t, p.position, p.yaw

        for left, right, spine in commands:
            sim.reset()
            t, xy, yaw = walk_turn(
                lambda a, b, c: sim.tick(LocomotionCommand(a, b, c)),
                pose,
                left,
                right,
                spine,
                seconds,
                sim.period,
            )
            rows.append(
                measure_turn(
                    t, xy, yaw, left, right, spine, 1.0 / cfg.gait.frequency_hz, transient_s
                )
            )
    return rows
