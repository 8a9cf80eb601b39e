"""Batched support margins and the lockstep walk recorder agree with the per-sample functions."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard.lockstep import CCW_LEGS, LockstepRobot, WalkRecorder
from onboard.locomotion.command import LocomotionCommand
from onboard.locomotion.kinematics import LEG_ORDER
from onboard.walk_metrics import (
    ordered_polygon_margins,
    polygon_margin,
    support_margin,
    support_margins,
)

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


def test_the_recorder_stores_what_the_per_tick_queries_return() -> None:
    with LockstepRobot() as sim:
        sim.reset()
        rec = WalkRecorder(sim, 120, contact_every=4)
        stance, contact, poses = [], [], []
        for k in range(120):
            sim.tick(LocomotionCommand(0.06, 0.06, 0.0))
            rec.record()
            poses.append(sim.trunk_pose())
            stance.append(sim.stance_margin())
            if k % 4 == 0:
                contact.append(sim.contact_margin())
        assert np.array_equal(rec.t, [p.t for p in poses])
        assert np.allclose(rec.position, [p.position for p in poses], atol=0.0)
        assert np.allclose(rec.quaternions(), [p.quaternion for p in poses], atol=0.0)
        assert np.allclose(rec.stance_margins(), stance, atol=1e-12)
        assert np.allclose(rec.contact_margins(), contact, atol=1e-12)
        assert rec.feet.shape == (120, len(LEG_ORDER), 3)
        assert set(CCW_LEGS) == set(LEG_ORDER)
