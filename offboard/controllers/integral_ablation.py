"""An inference-time ablation of integral compensation: a policy whose integral term is scaled by
a constant (0 removes it), the rest unchanged.

The integral term is the integral input of the observation (SAC-IC as in the paper), or the
integral action of a residual policy's prior (pure pursuit with integral,
offboard/controllers/pursuit_integral.py), whose two integrals' gains are then scaled: the
cross-track integral's and the turning gain's adaptation rate. The paper's comparison of
SAC-IC with SAC trains two networks; scaling the integral of one trained network instead shows
what its integral term does (`salamander eval --integral-scale K`, docs/comparison.md).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from offboard.controllers.base import ControlInput, Controller
from offboard.controllers.pursuit_integral import PursuitIntegralController
from offboard.observation import ObservationConfig, observation_size
from wire.command import LocomotionCommand

#: The largest scale accepted: beyond ten times the trained input the policy is far outside what
#: it was trained on, which says nothing about its integral term.
MAX_SCALE = 10.0


class NoIntegralError(ValueError):
    """The controller given an integral scale reads no integral term."""


class IntegralScaled(Controller):
    """``policy`` with the integral entries of its observation multiplied by ``scale``, and its
    prior's integral gains too when its prior has integral action (the wrapped policy's prior is
    replaced by that scaled one)."""

    def __init__(self, policy: Controller, scale: float) -> None:
        prior = getattr(policy, "prior", None)
        in_prior = isinstance(prior, PursuitIntegralController)
        if policy.observation_integral is not True and not in_prior:
            raise NoIntegralError(
                f"{type(policy).__name__} reads no integral term; an integral scale applies to "
                "a policy with integral compensation"
            )
        if not (math.isfinite(scale) and 0.0 <= scale <= MAX_SCALE):
            raise ValueError(f"integral scale must be within [0, {MAX_SCALE:g}], got {scale!r}")
        super().__init__(policy.cfg, policy.limits)
        self.policy = policy
        self.scale = float(scale)
        self._version = int(policy.observation_version or 2)
        self._k = 0  # integral entries of the observation to scale
        if policy.observation_integral:
            # The integral sums follow the window's 2 n entries: as many as the window of 0
            # points leaves in the observation.
            self._k = observation_size(ObservationConfig(integral=True, version=self._version), 0)
        if in_prior:
            c = prior.cfg
            # The sums' bounds are a curvature and a gain: keep them, so only the rates change.
            scaled = replace(
                c,
                integral_gain=c.integral_gain * self.scale,
                adaptation_gain=c.adaptation_gain * self.scale,
            )
            policy.prior = PursuitIntegralController(scaled, prior.limits)

    @property
    def observation_integral(self) -> bool | None:
        """The wrapped policy's: whether it reads the integral terms."""
        return self.policy.observation_integral

    @property
    def observation_version(self) -> int:
        """The wrapped policy's observation version."""
        return self._version

    def reset(self) -> None:
        """Reset the wrapped policy."""
        self.policy.reset()

    def act(self, inp: ControlInput) -> LocomotionCommand:
        """The wrapped policy's command for the observation with its integral entries scaled."""
        if not self._k:
            return self.policy.act(inp)
        obs = np.array(inp.observation, dtype=np.float32)
        obs[-self._k :] *= np.float32(self.scale)
        return self.policy.act(replace(inp, observation=obs))
