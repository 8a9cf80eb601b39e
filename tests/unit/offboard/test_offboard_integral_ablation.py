"""The integral ablation: a SAC-IC policy's integral input scaled, the rest of its input kept."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.controllers.base import ControlInput, Controller
from offboard.controllers.integral_ablation import IntegralScaled, NoIntegralError
from offboard.geometry import Pose2D
from offboard.paths import make_path
from wire.command import CommandLimits, LocomotionCommand


class Recording(Controller):
    """A policy that records the observations it is given."""

    def __init__(self, integral: bool = True, version: int = 3) -> None:
        super().__init__(None, CommandLimits())
        self._integral, self._version = integral, version
        self.seen: list[np.ndarray] = []
        self.resets = 0

    @property
    def observation_integral(self) -> bool:
        return self._integral

    @property
    def observation_version(self) -> int:
        return self._version

    def reset(self) -> None:
        self.resets += 1

    def act(self, inp: ControlInput) -> LocomotionCommand:
        self.seen.append(inp.observation)
        return LocomotionCommand(0.05, 0.05, 0.0)


def _input(observation: list[float]) -> ControlInput:
    obs = np.array(observation, dtype=np.float32)
    path = make_path("straight", 0.05)
    return ControlInput(0.0, Pose2D(0.0, 0.0, 0.0), np.zeros((5, 2)), obs, path, 0, 0.1)


def test_a_version_3_policy_gets_its_one_integral_entry_scaled():
    policy = Recording(version=3)
    IntegralScaled(policy, 0.5).act(_input([0.1, 0.2, 0.3, 0.4, 0.8]))
    assert policy.seen[0].tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.4])


def test_a_version_2_policy_gets_both_integral_sums_scaled():
    policy = Recording(version=2)
    IntegralScaled(policy, 0.0).act(_input([0.1, 0.2, 0.3, 0.4, 0.8, -0.6]))
    assert policy.seen[0].tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.0, 0.0])


def test_a_scale_of_one_passes_the_observation_unchanged():
    policy = Recording()
    inp = _input([0.1, -0.2, 0.3, 0.4, 0.7])
    IntegralScaled(policy, 1.0).act(inp)
    assert np.array_equal(policy.seen[0], inp.observation)


def test_the_caller_observation_is_not_changed():
    inp = _input([0.1, -0.2, 0.3, 0.4, 0.7])
    IntegralScaled(Recording(), 0.0).act(inp)
    assert inp.observation[-1] == np.float32(0.7)


def test_it_reads_the_observation_the_policy_reads_and_resets_it():
    policy = Recording(version=2)
    scaled = IntegralScaled(policy, 0.0)
    scaled.reset()
    assert (scaled.observation_integral, scaled.observation_version) == (True, 2)
    assert policy.resets == 1


def test_a_controller_without_an_integral_term_is_refused():
    with pytest.raises(NoIntegralError, match="reads no integral term"):
        IntegralScaled(Recording(integral=False), 0.0)


@pytest.mark.parametrize("scale", [-0.1, 10.5, float("nan"), float("inf")])
def test_a_scale_outside_zero_to_ten_is_refused(scale: float):
    with pytest.raises(ValueError, match="integral scale must be within"):
        IntegralScaled(Recording(), scale)


def test_a_policy_over_pursuit_with_integral_gets_its_priors_gains_scaled():
    from offboard.controllers.pursuit_integral import PursuitIntegralController

    policy = Recording(integral=False)
    policy.prior = PursuitIntegralController(None, CommandLimits())
    inp = _input([0.1, 0.2, 0.3, 0.4])
    scaled = IntegralScaled(policy, 0.25)
    scaled.act(inp)
    assert policy.prior.cfg.integral_gain == pytest.approx(0.25 * 20.0)
    assert policy.prior.cfg.adaptation_gain == pytest.approx(0.25 * 30.0)
    assert policy.seen[0].tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4])  # no input scaled
    assert scaled.observation_integral is False


def test_a_policy_over_plain_pure_pursuit_has_no_integral_to_scale():
    from offboard.controllers.pure_pursuit import PurePursuitController

    policy = Recording(integral=False)
    policy.prior = PurePursuitController(None, CommandLimits())
    with pytest.raises(NoIntegralError):
        IntegralScaled(policy, 0.5)
