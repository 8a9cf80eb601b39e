"""A perturbed simulated robot and mocap for one run: latency, mocap noise and dropouts, friction,
the trunk's mass, servo gain and a spine calibration residual.

Every field of :class:`Perturbation` defaults to the nominal value. :func:`perturbed_robot` builds
a :class:`~simulation.lockstep.LockstepRobot` with the robot-side changes, each of which holds
across ``reset()``; :func:`perturbed_mocap` returns the mocap config with the mocap-side ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from hal.robot import RobotDescription, load_robot
from simulation.lockstep import LockstepRobot
from simulation.mocap_stream import SimMocapConfig

#: Allowed range of each field (inclusive); ``None`` fields are left as configured.
_RANGES = {
    "command_latency_s": (0.0, 0.5),
    "mocap_noise_m": (0.0, 0.1),
    "mocap_dropout": (0.0, 1.0),
    "friction_scale": (0.05, 10.0),
    "trunk_mass_scale": (0.1, 10.0),
    "kp_scale": (0.05, 10.0),
    "spine_offset_rad": (-0.3, 0.3),
}


@dataclass(frozen=True)
class Perturbation:
    """Changes to the nominal simulated robot and mocap; the defaults change nothing.

    ``command_latency_s``, ``mocap_noise_m`` and ``mocap_dropout`` (chance that a frame is
    untracked) replace the configured values when given; the scales multiply the model's nominal
    friction, the trunk body's mass and inertia, and the servo gains; ``spine_offset_rad`` is a
    zero-offset residual shared by the spine servos.
    """

    command_latency_s: float | None = None
    mocap_noise_m: float | None = None
    mocap_dropout: float | None = None
    friction_scale: float = 1.0
    trunk_mass_scale: float = 1.0
    kp_scale: float = 1.0
    spine_offset_rad: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            lo, hi = _RANGES[f.name]
            if not (isinstance(v, int | float) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"perturbation {f.name}: {v!r} is outside [{lo}, {hi}]")

    @property
    def dynamics(self) -> bool:
        """Whether friction, servo gain or command latency differ from the driver's nominal."""
        return (
            self.friction_scale != 1.0 or self.kp_scale != 1.0 or self.command_latency_s is not None
        )


def body_mass_overrides(robot: RobotDescription, body: str, scale: float) -> dict[str, np.ndarray]:
    """Scene overrides (``MujocoDriver(scene_overrides=...)``) that scale the mass and inertia of
    ``body`` alone by ``scale``.

    The driver takes its nominal masses from the model after the overrides, so the change holds
    across every reset and composes with the driver's whole-robot mass randomization.
    """
    import mujoco

    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"mass scale of body {body!r} must be a finite number > 0, got {scale!r}")
    model = robot.load_model(scene=True)
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if i < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, k) for k in range(model.nbody)]
        raise ValueError(
            f"body {body!r} is not in {robot.scene_path}; bodies: {', '.join(map(str, names))}"
        )
    mass, inertia = model.body_mass.copy(), model.body_inertia.copy()
    mass[i] *= scale
    inertia[i] *= scale
    return {"body_mass": mass, "body_inertia": inertia}


def perturbed_robot(
    p: Perturbation, robot: RobotDescription | str = "salamander", **kwargs: Any
) -> LockstepRobot:
    """A lockstep robot with the robot-side changes of ``p`` (``kwargs`` go to the robot)."""
    desc = robot if isinstance(robot, RobotDescription) else load_robot(robot)
    if p.trunk_mass_scale != 1.0:
        kwargs["scene_overrides"] = {
            **kwargs.get("scene_overrides", {}),
            **body_mass_overrides(desc, desc.spec.trunk_body, p.trunk_mass_scale),
        }
    sim = LockstepRobot(desc, **kwargs)
    try:
        if p.dynamics:
            sim.driver.randomize(p.friction_scale, 1.0, p.kp_scale, p.command_latency_s)
        if p.spine_offset_rad != 0.0:
            sim.driver.set_joint_offsets({j: p.spine_offset_rad for j in desc.spec.spine})
    except BaseException:
        sim.close()
        raise
    return sim


def perturbed_mocap(cfg: SimMocapConfig, p: Perturbation) -> SimMocapConfig:
    """``cfg`` with the mocap noise and dropout chance of ``p`` where it gives them."""
    changes: dict[str, float] = {}
    if p.mocap_noise_m is not None:
        changes["noise_m"] = p.mocap_noise_m
    if p.mocap_dropout is not None:
        changes["dropout_prob"] = p.mocap_dropout
    return replace(cfg, **changes) if changes else cfg
