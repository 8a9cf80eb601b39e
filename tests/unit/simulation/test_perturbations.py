"""A perturbed run changes only what it names, and its changes hold across resets."""

from __future__ import annotations

import numpy as np
import pytest

from hal.robot import load_robot
from simulation.mocap_stream import SimMocapConfig
from simulation.perturbations import (
    Perturbation,
    body_mass_overrides,
    perturbed_mocap,
    perturbed_robot,
)


def test_the_trunk_mass_scale_changes_the_trunk_body_alone_and_holds_across_resets() -> None:
    robot = load_robot("salamander")
    nominal = robot.load_model(scene=True)
    trunk = next(i for i in range(nominal.nbody) if nominal.body(i).name == robot.spec.trunk_body)
    with perturbed_robot(Perturbation(trunk_mass_scale=1.2), robot) as sim:
        for _ in range(2):
            sim.reset()
            mass = sim.driver.model.body_mass
            assert mass[trunk] == pytest.approx(1.2 * nominal.body_mass[trunk])
            others = np.arange(nominal.nbody) != trunk
            np.testing.assert_allclose(mass[others], nominal.body_mass[others])
            np.testing.assert_allclose(
                sim.driver.model.body_inertia[trunk], 1.2 * nominal.body_inertia[trunk]
            )


def test_the_spine_residual_offsets_every_spine_servo_and_no_other() -> None:
    robot = load_robot("salamander")
    with perturbed_robot(Perturbation(), robot) as sim:
        sim.reset()
        nominal = sim.driver.read_state().position
    with perturbed_robot(Perturbation(spine_offset_rad=0.05), robot) as sim:
        sim.reset()
        delta = sim.driver.read_state().position - nominal
        shifted = dict(zip(sim.driver.joint_names, delta, strict=True))
    assert {j for j, v in shifted.items() if abs(v) > 1e-9} == set(robot.spec.spine)
    assert all(shifted[j] == pytest.approx(0.05) for j in robot.spec.spine)


def test_the_command_latency_and_servo_gain_take_effect_at_the_reset() -> None:
    with perturbed_robot(Perturbation(command_latency_s=0.05, kp_scale=0.7)) as sim:
        sim.reset()
        assert sim.driver.latency == pytest.approx(0.05)
        assert sim.driver.sim._kp_scale == pytest.approx(0.7)


def test_the_mocap_keeps_its_config_unless_the_perturbation_names_noise_or_dropouts() -> None:
    base = SimMocapConfig(noise_m=0.001, rate_hz=120.0)
    assert perturbed_mocap(base, Perturbation(friction_scale=0.5)) is base
    got = perturbed_mocap(base, Perturbation(mocap_noise_m=0.005, mocap_dropout=0.1))
    assert (got.noise_m, got.dropout_prob, got.rate_hz) == (0.005, 0.1, 120.0)


def test_an_out_of_range_perturbation_names_the_field_and_its_range() -> None:
    with pytest.raises(ValueError, match=r"kp_scale: 0\.0 is outside \[0\.05, 10\.0\]"):
        Perturbation(kp_scale=0.0)


def test_scaling_an_unknown_body_names_it_and_lists_the_bodies() -> None:
    with pytest.raises(ValueError, match=r"body 'tail' is not in .*bodies: world, trunk"):
        body_mass_overrides(load_robot("salamander"), "tail", 1.2)
