"""An inference-time ablation of integral compensation: a SAC-IC policy whose integral input is
scaled by a constant (0 removes it) while the rest of its observation is passed unchanged.

The paper's comparison of SAC-IC with SAC trains two networks; scaling the integral of one trained
network instead shows what that network does with its integral term: the offset it removes and
the slow weave it brings (`salamander eval --integral-scale K`, docs/comparison.md).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from offboard.controllers.base import ControlInput, Controller
from offboard.observation import ObservationConfig, observation_size
from wire.command import LocomotionCommand

#: The largest scale accepted: beyond ten times the trained input the policy is far outside what
#: it was trained on, which says nothing about its integral term.
MAX_SCALE = 10.0


class NoIntegralError(ValueError):
    """The controller given an integral scale reads no integral term."""


class IntegralScaled(Controller):
    """``policy`` with the integral entries of its observation multiplied by ``scale``."""

    def __init__(self, policy: Controller, scale: float) -> None:
        if policy.observation_integral is not True:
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
        # The integral sums follow the window's 2 n entries: as many as the window of 0 points
        # leaves in the observation.
        cfg = ObservationConfig(integral=True, version=self._version)
        self._k = observation_size(cfg, 0)

    @property
    def observation_integral(self) -> bool:
        """True: the wrapped policy reads the integral terms."""
        return True

    @property
    def observation_version(self) -> int:
        """The wrapped policy's observation version."""
        return self._version

    def reset(self) -> None:
        """Reset the wrapped policy."""
        self.policy.reset()

    def act(self, inp: ControlInput) -> LocomotionCommand:
        """The wrapped policy's command for the observation with its integral entries scaled."""
        obs = np.array(inp.observation, dtype=np.float32)
        obs[-self._k :] *= np.float32(self.scale)
        return self.policy.act(replace(inp, observation=obs))
