"""ActorAverage: the Polyak average of the actor that training evaluates and exports."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from offboard.training.averaging import ActorAverage


def net(value: float) -> nn.Module:
    m = nn.Linear(2, 1)
    with torch.no_grad():
        for p in m.parameters():
            p.fill_(value)
    return m


def test_one_update_moves_the_average_by_tau_towards_the_live_weights():
    avg = ActorAverage(net(0.0), tau=0.1)
    avg.update(net(1.0))
    for p in avg.actor.parameters():
        assert torch.allclose(p, torch.full_like(p, 0.1))


def test_n_updates_at_once_equal_n_single_updates():
    a, b = ActorAverage(net(0.0), tau=0.05), ActorAverage(net(0.0), tau=0.05)
    live = net(2.0)
    a.update(live, n_updates=3)
    for _ in range(3):
        b.update(live)
    for pa, pb in zip(a.actor.parameters(), b.actor.parameters(), strict=True):
        assert torch.allclose(pa, pb)


def test_the_average_is_a_copy_that_training_does_not_touch():
    live = net(0.0)
    avg = ActorAverage(live, tau=0.5)
    with torch.no_grad():
        next(live.parameters()).fill_(7.0)
    assert float(next(avg.actor.parameters()).flatten()[0]) == 0.0
    assert not any(p.requires_grad for p in avg.actor.parameters())


def test_saved_average_reloads_and_a_different_tau_is_refused(tmp_path):
    avg = ActorAverage(net(0.0), tau=0.2)
    avg.update(net(1.0))
    avg.save(tmp_path / "avg.pt")
    again = ActorAverage(net(5.0), tau=0.2)
    again.load(tmp_path / "avg.pt")
    for pa, pb in zip(avg.actor.parameters(), again.actor.parameters(), strict=True):
        assert torch.equal(pa, pb)
    with pytest.raises(ValueError, match=r"tau 0\.2.*--actor-average"):
        ActorAverage(net(0.0), tau=0.1).load(tmp_path / "avg.pt")


@pytest.mark.parametrize("tau", [0.0, -0.1, 1.5])
def test_tau_outside_0_1_is_refused(tau):
    with pytest.raises(ValueError, match="tau"):
        ActorAverage(net(0.0), tau=tau)
