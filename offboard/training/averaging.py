"""A Polyak average of the SAC actor's weights, the policy that is evaluated and exported.

At the paper's learning rate (2e-3) the live actor keeps moving between evaluations, so one
snapshot may track well and the next drift by centimetres. The average over the last ~1/tau
updates sits in the middle of that wandering; SAC itself keeps using the live actor.
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch
from torch import nn


class ActorAverage:
    """Exponential moving average ``avg <- (1 - tau) avg + tau live`` of an actor's parameters."""

    def __init__(self, actor: nn.Module, tau: float) -> None:
        if not 0.0 < tau <= 1.0:
            raise ValueError(f"actor averaging tau must be in (0, 1], got {tau!r}")
        self.tau = float(tau)
        self.actor = copy.deepcopy(actor).eval()
        for p in self.actor.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, live: nn.Module, n_updates: int = 1) -> None:
        """Fold in ``live`` as if it had been averaged after each of ``n_updates`` updates."""
        if n_updates < 1:
            return
        keep = (1.0 - self.tau) ** n_updates
        for avg, cur in zip(self.actor.parameters(), live.parameters(), strict=True):
            avg.mul_(keep).add_(cur.detach(), alpha=1.0 - keep)

    def save(self, path: str | Path) -> None:
        """Write the averaged weights (``torch.save`` of the state dict)."""
        torch.save({"tau": self.tau, "state": self.actor.state_dict()}, Path(path))

    def load(self, path: str | Path) -> None:
        """Read weights written by :meth:`save`; a different tau or shape is an error."""
        blob = torch.load(Path(path), map_location="cpu", weights_only=True)
        if float(blob["tau"]) != self.tau:
            raise ValueError(
                f"{path}: averaged with tau {blob['tau']}, this run uses {self.tau}; "
                "resume with the run's --actor-average"
            )
        self.actor.load_state_dict(blob["state"])
