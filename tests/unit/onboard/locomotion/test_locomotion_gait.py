"""Walking gait: eq. 14 phases, three feet always down, foot trajectories, body shift."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hal.robot import RobotDescription
from onboard.locomotion.config import GaitConfig, SpineConfig, load_locomotion_config
from onboard.locomotion.gait import BodyShift, foot_offset, leg_phases
from onboard.locomotion.kinematics import LEG_ORDER, LegKinematics
from onboard.locomotion.spine import SpineOscillator
from simulation.walk_metrics import support_margin


def test_leg_phases_follow_eq_14() -> None:
    cfg = GaitConfig()
    phases = dict(zip(LEG_ORDER, leg_phases(0.0, cfg), strict=True))
    # Leg phase = global phase - offset: RF starts its cycle first, then LH, LF, RH.
    assert phases == pytest.approx({"RF": 0.0, "LH": 0.75, "LF": 0.5, "RH": 0.25})


def test_at_most_one_leg_swings_at_a_time() -> None:
    cfg = GaitConfig(duty_factor=0.85)
    for phase in np.linspace(0.0, 1.0, 2001):
        stance = [foot_offset(p, 0.06, 0.03, cfg.duty_factor)[2] for p in leg_phases(phase, cfg)]
        assert sum(stance) >= 3


def test_swing_order_is_rf_lh_lf_rh() -> None:
    cfg = GaitConfig(duty_factor=0.8)
    order = []
    for phase in np.linspace(0.0, 0.999, 1000):
        for leg, p in zip(LEG_ORDER, leg_phases(phase, cfg), strict=True):
            if not foot_offset(p, 0.06, 0.03, cfg.duty_factor)[2] and leg not in order:
                order.append(leg)
    assert order == ["RF", "LH", "LF", "RH"]


@pytest.mark.parametrize("stride", [0.06, -0.06])
def test_stance_sweeps_the_stride_at_constant_speed_against_the_walking_direction(
    stride: float,
) -> None:
    duty = 0.8
    ps = np.linspace(1 - duty, 1.0 - 1e-9, 50)
    xs = np.array([foot_offset(p, stride, 0.03, duty)[0] for p in ps])
    assert all(foot_offset(p, stride, 0.03, duty)[2] for p in ps)
    assert xs[0] == pytest.approx(stride / 2) and xs[-1] == pytest.approx(-stride / 2, abs=1e-6)
    np.testing.assert_allclose(np.diff(xs), np.diff(xs)[0], rtol=1e-6)


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.08, 0.08), st.floats(0.0, 0.06), st.floats(0.76, 0.95))
@example(0.0, 0.0546875, 0.9417368383129839)  # a short swing whose apex fell between grid samples
def test_foot_trajectory_is_continuous_over_the_cycle(
    stride: float, lift: float, duty: float
) -> None:
    # The grid plus the swing apex itself (mid-swing), so the height check is exact.
    ps = np.sort(np.append(np.linspace(0.0, 1.0, 4001), 0.5 * (1.0 - duty)))
    pts = np.array([foot_offset(p % 1.0, stride, lift, duty)[:2] for p in ps])
    steps = np.abs(np.diff(pts, axis=0)).max()
    assert steps < 0.002  # no jump larger than 2 mm between 1/4000-cycle samples
    assert max(pts[:, 1]) == pytest.approx(lift, abs=1e-6)
    assert min(pts[:, 1]) == pytest.approx(0.0, abs=1e-12)


def test_body_shift_puts_the_centre_inside_each_support_triangle(
    robot: RobotDescription, kin: LegKinematics
) -> None:
    cfg = load_locomotion_config(robot).gait
    feet, _ = kin.forward(kin.home_legs(), jacobian=False)
    nominal = (feet + kin._girdle_pos)[:, :2]
    centre = nominal.mean(axis=0)
    shift = BodyShift([tuple(p) for p in nominal.tolist()], cfg)
    for k, leg in enumerate(LEG_ORDER):
        mid_swing = cfg.phase_offsets[leg] + 0.5 * (1 - cfg.duty_factor)
        support = np.delete(nominal, k, axis=0)
        # Without a shift the centre sits on the support triangle's diagonal edge.
        assert support_margin(centre, support) == pytest.approx(0.0, abs=1e-9)
        sx, sy = shift(mid_swing)
        assert support_margin(centre + np.array([sx, sy]), support) > 0.5 * cfg.body_shift_m


def test_body_shift_is_smooth(robot: RobotDescription, kin: LegKinematics) -> None:
    cfg = load_locomotion_config(robot).gait
    feet, _ = kin.forward(kin.home_legs(), jacobian=False)
    shift = BodyShift([tuple(p) for p in (feet + kin._girdle_pos)[:, :2].tolist()], cfg)
    s = np.array([shift(p) for p in np.linspace(0, 2, 2001)])
    assert np.abs(np.diff(s, axis=0)).max() < 2 * math.pi * 2 * cfg.body_shift_m / 1000 * 2


def test_spine_oscillator_follows_eq_11_to_13() -> None:
    cfg = SpineConfig(amplitudes_rad=[0.1, 0.2, 0.3], phase_lag_rad=0.0)
    osc = SpineOscillator(cfg)
    for phase in (0.0, 0.1, 0.37):
        q = osc.angles(phase, offset=0.05)
        expected = [
            a * math.cos(2 * math.pi * phase + p) + 0.05
            for a, p in zip([0.1, 0.2, 0.3], [0.0, math.pi, 0.0], strict=True)
        ]
        assert q == pytest.approx(expected)


def test_a_standing_spine_holds_only_the_offset() -> None:
    osc = SpineOscillator(SpineConfig())
    assert osc.angles(0.3, offset=0.1, activity=0.0) == pytest.approx([0.1, 0.1, 0.1])
