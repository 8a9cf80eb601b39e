"""A Polyak average of the SAC actor's weights, the policy that is evaluated and exported.

At the paper's learning rate (2e-3) the live actor keeps moving between evaluations, so one
snapshot may track well and the next drift by centimetres. The average over the last ~1/tau
updates sits in the middle of that wandering; SAC itself keeps using the live actor.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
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

    def follow(self, model: Any, n_updates: int = 1) -> None:
        """:meth:`update` from SAC ``model``'s live actor (SB3 or sbx)."""
        from offboard.training.backends import torch_actor

        self.update(torch_actor(model), n_updates)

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


class JaxActorAverage(ActorAverage):
    """:class:`ActorAverage` of an sbx model, averaged on the JAX parameters themselves (one
    compiled expression per step instead of a copy into torch); :attr:`actor`, :meth:`save`
    and :meth:`load` go through the torch mirror, so the files and the export are the same."""

    def __init__(self, model: Any, tau: float) -> None:
        import jax

        from offboard.training.backends import torch_actor

        self._synced = True  # before the base class stores the mirror through the setter
        super().__init__(torch_actor(model), tau)
        self._params = jax.tree_util.tree_map(lambda w: w, model.policy.actor_state.params)

        @jax.jit
        def fold(avg: Any, live: Any, keep: Any) -> Any:
            return jax.tree_util.tree_map(lambda a, c: keep * a + (1.0 - keep) * c, avg, live)

        self._fold = fold

    def follow(self, model: Any, n_updates: int = 1) -> None:
        """Fold in ``model``'s live JAX actor as if after each of ``n_updates`` updates."""
        if n_updates < 1:
            return
        keep = np.float32((1.0 - self.tau) ** n_updates)
        self._params = self._fold(self._params, model.policy.actor_state.params, keep)
        self._synced = False

    @property
    def actor(self) -> nn.Module:
        """The averaged actor as a torch module (copied from the JAX average when it moved)."""
        if not self._synced:
            from offboard.training.backends import copy_jax_actor

            copy_jax_actor(self._params, self._torch)
            self._synced = True
        return self._torch

    @actor.setter
    def actor(self, module: nn.Module) -> None:
        self._torch = module

    def load(self, path: str | Path) -> None:
        """Read weights written by :meth:`save` into both the torch mirror and the JAX average."""
        from offboard.training.backends import jax_params_from_torch

        super().load(path)
        self._params = jax_params_from_torch(self._torch, self._params)
        self._synced = True
