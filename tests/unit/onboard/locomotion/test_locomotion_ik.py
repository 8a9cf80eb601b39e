"""Leg IK by damped least squares (eq. 8-10): accuracy, singularity, unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard.locomotion.config import IKConfig
from onboard.locomotion.dls import dls_step, sym3_min_eig
from onboard.locomotion.ik import LegIK
from onboard.locomotion.kinematics import LegKinematics

SHOULDER_TO_FOOT_MAX = 0.10 + 0.13  # upper arm + forearm of model.xml, for the reach checks


def random_reachable(kin: LegKinematics, rng: np.random.Generator) -> np.ndarray:
    lo, hi = kin.lower + 0.1, kin.upper - 0.1
    q = rng.uniform(lo, hi)
    q[:, 3] = rng.uniform(0.4, 1.8, 4)  # away from the stretched knee
    return q


def test_reachable_targets_are_solved_to_below_a_millimetre(kin: LegKinematics) -> None:
    ik = LegIK(kin, IKConfig())
    rng = np.random.default_rng(1)
    for _ in range(20):
        q_goal = random_reachable(kin, rng)
        target, _ = kin.forward(q_goal, jacobian=False)
        res = ik.solve(kin.home_legs(), target.copy(), iterations=150)
        err = ik.foot_error(res.q, target)
        assert err.max() < 1e-3, err
        assert not res.unreachable.any()


def test_warm_started_single_iterations_track_a_moving_target(kin: LegKinematics) -> None:
    ik = LegIK(kin, IKConfig(iterations=1))
    q = kin.home_legs()
    feet0, _ = kin.forward(q, jacobian=False)
    feet0 = feet0.copy()
    worst = 0.0
    for k in range(400):  # 2 s at 200 Hz of a 3 cm circle in the sagittal plane
        a = 2 * np.pi * k / 200
        target = feet0 + 0.03 * np.array([np.cos(a) - 1.0, 0.0, np.sin(a)])
        q = ik.solve(q, target).q
        worst = max(worst, ik.foot_error(q, target).max())
    assert worst < 1e-3


def test_jacobian_matches_finite_differences_of_the_forward_kinematics(kin: LegKinematics) -> None:
    q = kin.home_legs() + 0.1
    feet, J = kin.forward(q)
    feet = feet.copy()
    eps = 1e-6
    for j in range(4):
        dq = np.zeros((4, 4))
        dq[:, j] = eps
        plus, _ = kin.forward(q + dq, jacobian=False)
        np.testing.assert_allclose((plus - feet) / eps, J[:, :, j], atol=1e-5)


def test_damping_is_off_away_from_the_singularity(kin: LegKinematics) -> None:
    ik = LegIK(kin, IKConfig())
    feet, _ = kin.forward(kin.home_legs(), jacobian=False)
    _, _, damped = ik.step(kin.home_legs(), feet + 0.01)
    assert not damped.any()


def test_at_the_stretched_leg_singularity_damping_turns_on_and_steps_stay_bounded(
    kin: LegKinematics,
) -> None:
    cfg = IKConfig(iterations=1, max_step_rad=0.05)
    ik = LegIK(kin, cfg)
    stretched = np.zeros((4, 4))  # knee 0: the leg is a straight line, J loses rank
    target, _ = kin.forward(stretched, jacobian=False)
    q = stretched.copy()
    _, _, damped = ik.step(q, target.copy())
    assert damped.all()
    # Drive the target through and past the singularity, tick by tick.
    direction = target / np.linalg.norm(target, axis=1, keepdims=True)
    for k in range(200):
        goal = target + direction * (0.002 * k - 0.1)
        q_new = ik.solve(q, goal).q
        assert np.isfinite(q_new).all()
        assert np.abs(q_new - q).max() <= cfg.max_step_rad + 1e-12
        assert (q_new >= kin.lower).all() and (q_new <= kin.upper).all()
        q = q_new


def test_an_unreachable_target_gives_the_closest_reachable_point_and_a_flag(
    kin: LegKinematics,
) -> None:
    import mujoco

    ik = LegIK(kin, IKConfig())
    home = kin.home_legs()
    feet, _ = kin.forward(home, jacobian=False)
    feet = feet.copy()
    site = mujoco.mj_name2id(kin.model, mujoco.mjtObj.mjOBJ_SITE, "LF_shoulder")
    shoulder = kin.data.site_xpos[site] - kin._girdle_pos[0]
    target = feet.copy()
    target[0] = shoulder + np.array([0.0, 0.5, 0.0])  # half a metre out: the leg is 0.23 m
    res = ik.solve(home, target, iterations=80)
    assert res.unreachable[0] and not res.unreachable[1:].any()
    reached, _ = kin.forward(res.q, jacobian=False)
    # Closest reachable point: the leg stretched toward the target, at full reach.
    reach = np.linalg.norm(reached[0] - shoulder)
    assert reach == pytest.approx(SHOULDER_TO_FOOT_MAX, abs=0.005)
    direction = (reached[0] - shoulder) / reach
    assert direction @ np.array([0.0, 1.0, 0.0]) > 0.99
    assert np.isfinite(res.q).all()


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12),
    st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    st.floats(1e-4, 0.1),
)
def test_closed_form_dls_equals_the_matrix_formula(jac: list, dp: list, lam: float) -> None:
    J = np.array(jac).reshape(3, 4)
    cols = [tuple(J[:, j]) for j in range(4)]
    dq, damped = dls_step(cols, tuple(dp), [0.0] * 4, lam, 1e9, 0.0)
    assert damped  # threshold 1e9: always damped
    expected = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(3), np.array(dp))
    np.testing.assert_allclose(dq, expected, atol=1e-6 * (1 + np.abs(expected).max()))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=9, max_size=9))
def test_smallest_eigenvalue_formula_matches_numpy(values: list) -> None:
    m = np.array(values).reshape(3, 3)
    a = m @ m.T  # symmetric positive semi-definite, like J Jᵀ
    got = sym3_min_eig(a[0, 0], a[1, 1], a[2, 2], a[0, 1], a[0, 2], a[1, 2])
    assert got == pytest.approx(np.linalg.eigvalsh(a)[0], abs=1e-6 * (1 + np.abs(a).max()))


def test_posture_term_moves_only_in_the_null_space(kin: LegKinematics) -> None:
    q = kin.home_legs() + np.array([0.0, 0.0, 0.3, 0.0])  # twist away from posture
    _, J = kin.forward(q)
    cols = [tuple(J[0][:, j]) for j in range(4)]
    dq, _ = dls_step(cols, (0.0, 0.0, 0.0), list(kin.home_legs()[0] - q[0]), 0.0, 0.0, 0.5)
    assert np.linalg.norm(dq) > 1e-3  # it does move toward the posture...
    np.testing.assert_allclose(J[0] @ np.array(dq), 0.0, atol=1e-9)  # ...without moving the foot
