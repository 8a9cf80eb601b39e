"""Batched support margins and the lockstep walk recorder agree with the per-sample functions."""

from __future__ import annotations

import mujoco
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard.locomotion.kinematics import LEG_ORDER
from simulation.lockstep import CCW_LEGS, LockstepRobot, WalkRecorder
from simulation.walk_metrics import (
    ordered_polygon_margins,
    polygon_margin,
    support_margin,
    support_margins,
)
from wire.command import LocomotionCommand

coord = st.floats(-0.3, 0.3, allow_nan=False)
sample = st.tuples(
    st.tuples(coord, coord),
    st.lists(st.tuples(coord, coord), min_size=4, max_size=4),
    st.lists(st.booleans(), min_size=4, max_size=4),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(sample, min_size=1, max_size=12))
def test_batched_hull_margins_equal_support_margin_per_sample(samples: list) -> None:
    com = np.array([s[0] for s in samples])
    pts = np.array([s[1] for s in samples])
    mask = np.array([s[2] for s in samples])
    got = support_margins(com, pts, mask)
    for r in range(len(samples)):
        want = support_margin(com[r], pts[r][mask[r]])
        assert got[r] == want or abs(got[r] - want) <= 1e-12


def test_batched_ordered_margins_equal_polygon_margin_on_a_square() -> None:
    square = np.array([[(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]] * 3)
    com = np.array([(0.0, 0.0), (0.5, 0.0), (2.0, 0.0)])
    mask = np.array([[True] * 4, [True, True, False, True], [True, False, False, True]])
    got = ordered_polygon_margins(com, square, mask)
    for r in range(2):
        poly = [tuple(p) for p, keep in zip(square[r], mask[r], strict=True) if keep]
        assert got[r] == polygon_margin(com[r, 0], com[r, 1], poly)
    assert got[2] == -np.inf  # two feet: no polygon


def test_the_recorder_stores_the_state_at_the_start_of_each_ticks_last_physics_step() -> None:
    with LockstepRobot() as sim:
        sim.reset()
        core = sim.driver.sim
        m = core.model
        ref = mujoco.MjData(m)  # a replica stepped one physics step at a time
        mujoco.mj_copyData(ref, m, core.data)
        substeps = round(sim.period / core.timestep)
        rec = WalkRecorder(sim, 120, contact_every=4)
        want_t, want_sites, want_quat, want_com = [], [], [], []
        for _ in range(120):
            sim.tick(LocomotionCommand(0.06, 0.06, 0.0))
            rec.record()
            ref.ctrl[:] = core.data.ctrl
            mujoco.mj_step(m, ref, substeps - 1)
            mujoco.mj_kinematics(m, ref)
            mujoco.mj_comPos(m, ref)
            want_t.append(ref.time)
            want_sites.append(ref.site_xpos[np.r_[core.trunk_site, core.foot_sites]].copy())
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, ref.site_xmat[core.trunk_site])
            want_quat.append(quat)
            want_com.append(ref.subtree_com[core.trunk_body].copy())
            mujoco.mj_step(m, ref, 1)
        assert np.allclose(rec.t, want_t, rtol=0.0, atol=1e-12)
        sites = np.array(want_sites)
        assert np.array_equal(rec.position, sites[:, 0])
        to_leg_order = [core.legs.index(leg) for leg in LEG_ORDER]
        assert np.array_equal(rec.feet, sites[:, 1:][:, to_leg_order])
        assert np.array_equal(rec.quaternions(), want_quat)
        assert np.array_equal(rec.com[: rec.n], want_com)
        assert np.array_equal(ref.qpos, core.data.qpos)  # the replica stayed on the walk


def test_the_recorders_margins_are_the_per_sample_margins_of_what_it_stored() -> None:
    with LockstepRobot() as sim:
        sim.reset()
        rec = WalkRecorder(sim, 120, contact_every=4)
        touching = []
        for k in range(120):
            sim.tick(LocomotionCommand(0.06, 0.06, 0.0))
            rec.record()
            if k % 4 == 0:
                touching.append(sim.driver.foot_contacts())
        feet, com = rec.feet, rec.com[: rec.n]
        stance = [
            polygon_margin(
                com[k, 0],
                com[k, 1],
                [
                    tuple(feet[k, LEG_ORDER.index(leg), :2])
                    for leg in CCW_LEGS
                    if rec.stance[k, LEG_ORDER.index(leg)] > 0.5
                ],
            )
            for k in range(rec.n)
        ]
        assert np.allclose(rec.stance_margins(), stance, atol=1e-12)
        contact = [
            support_margin(
                com[4 * j], [feet[4 * j, i] for i, leg in enumerate(LEG_ORDER) if t[leg]]
            )
            for j, t in enumerate(touching)
        ]
        assert np.allclose(rec.contact_margins(), contact, atol=1e-12)
        assert rec.feet.shape == (120, len(LEG_ORDER), 3)
        assert set(CCW_LEGS) == set(LEG_ORDER)
