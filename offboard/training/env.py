"""`SalamanderPathEnv`: the paper's high-level MDP (Section III) as a Gymnasium env.

One step is one high-level control period: the action (l_left, l_right, phi) walks the onboard
locomotion controller on the MuJoCo driver in lockstep for that period, the mocap mock measures the
trunk, and the offboard service's high-level step (:class:`offboard.step.HighLevelStep`: pose
fusion, path tracker, supervisor) gives the observation (eq. 2-5) and the reward (eq. 7), with the
learner in the controller's place. Spaces and episode rules are tabled in docs/training.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

from hal.types import Pose2D
from offboard.closed_loop import HighLevelLoop
from offboard.controllers.base import ControlInput, Controller
from offboard.controllers.residual import NO_PRIOR, PRIORS, add_residual, prior_controller
from offboard.evaluation import COMPLETE, start_beside
from offboard.observation import observation_size
from offboard.path_generator import PathGeneratorConfig, sample_path
from offboard.paths import Path2D, make_path
from offboard.simulated_config import SimulatedOffboardConfig
from offboard.step import HighLevelStep, StepResult
from offboard.training.randomization import (
    NOMINAL,
    DomainRandomization,
    apply_dynamics,
    sample_mocap,
)
from simulation.lockstep import LockstepRobot
from simulation.mocap_stream import MocapMock
from typedconfig import ConfigError, bounded, choice
from wire.command import STOP, CommandLimits, LocomotionCommand

#: Periods the robot stands at reset waiting for its first mocap frame before giving up.
FIRST_POSE_PERIODS = 20
#: Episode end reasons of the supervisor's latched stops other than completion.
FAILURES = {"corridor": "left the corridor", "frozen": "mocap frozen"}


class AgentController(Controller):
    """The learner in the controller's place of the high-level step.

    A gymnasium env hands the observation out and gets the action back after the step has
    returned, so :meth:`act` answers with the learner's latest command (the env sets
    ``command`` from each action) and the env walks the new action whenever the step's verdict
    lets the robot walk.
    """

    def __init__(self, limits: CommandLimits) -> None:
        super().__init__(None, limits)
        self.command = STOP
        #: The input of the step's latest decision (a residual policy's prior acts on it).
        self.last_input: ControlInput | None = None

    def reset(self) -> None:
        """Stand until the first action."""
        self.command = STOP
        self.last_input = None

    def act(self, inp: ControlInput) -> LocomotionCommand:
        """The learner's latest command."""
        self.last_input = inp
        return self.command


@dataclass(frozen=True)
class ActionRanges:
    """Ranges of the learned action: strides l_left, l_right (m) and spine offset phi (rad)."""

    # Forward strides only (backing up never helps on these paths); a small spine range: bending
    # the spine also swings the trunk (where the mocap body is), which confuses early learning.
    stride: list[float] = field(
        default_factory=lambda: [0.0, 0.08], metadata={"lo": -0.2, "hi": 0.2}
    )
    spine: list[float] = field(
        default_factory=lambda: [-0.1, 0.1], metadata={"lo": -0.6, "hi": 0.6}
    )
    # none: the policy's output is the command. pure-pursuit, pure-pursuit-integral: the policy's
    # output is a correction of at most +-residual (stride m, spine rad) added to that
    # controller's command (offboard/controllers/residual.py); stride and spine above still bound
    # the sum.
    prior: str = choice(NO_PRIOR, (NO_PRIOR, *PRIORS))
    residual: list[float] = field(
        default_factory=lambda: [0.02, 0.1], metadata={"lo": 0.0, "hi": 0.6}
    )

    def __post_init__(self) -> None:
        for name in ("stride", "spine"):
            v = getattr(self, name)
            if len(v) != 2 or not v[0] < v[1]:
                raise ConfigError("action ranges", name, f"must be [low, high], low < high: {v!r}")
        if len(self.residual) != 2 or not min(self.residual) > 0.0:
            raise ConfigError(
                "action ranges", "residual", f"must be [stride, spine], both > 0: {self.residual!r}"
            )
        if self.prior not in (NO_PRIOR, *PRIORS):
            raise ConfigError(
                "action ranges", "prior", f"must be one of {NO_PRIOR}, {', '.join(PRIORS)}"
            )

    @property
    def low(self) -> np.ndarray:
        """Lower bounds (3,) of (l_left, l_right, phi)."""
        return np.array((self.stride[0], self.stride[0], self.spine[0]))

    @property
    def high(self) -> np.ndarray:
        """Upper bounds (3,) of (l_left, l_right, phi)."""
        return np.array((self.stride[1], self.stride[1], self.spine[1]))

    @classmethod
    def for_prior(cls, prior: str, limits: CommandLimits, **kwargs: Any) -> ActionRanges:
        """Ranges of a residual policy over ``prior``: the strides' sum bounded by the robot's
        stride limits, so the prior's backward stride on a sharp turn is kept."""
        return cls(prior=prior, stride=[limits.stride_min, limits.stride_max], **kwargs)

    @property
    def policy_low(self) -> np.ndarray:
        """Lower bounds (3,) of what the policy outputs: the command's, or with a prior the
        correction's."""
        if self.prior == NO_PRIOR:
            return self.low
        ds, dphi = self.residual
        return np.array((-ds, -ds, -dphi))

    @property
    def policy_high(self) -> np.ndarray:
        """Upper bounds (3,) of what the policy outputs (see :attr:`policy_low`)."""
        if self.prior == NO_PRIOR:
            return self.high
        ds, dphi = self.residual
        return np.array((ds, ds, dphi))

    def check_inside(self, limits: CommandLimits) -> None:
        """Raise a ConfigError when a range leaves the robot's command limits."""
        if self.stride[0] < limits.stride_min or self.stride[1] > limits.stride_max:
            raise ConfigError(
                "action ranges",
                "stride",
                f"{self.stride} is outside the command limits "
                f"[{limits.stride_min}, {limits.stride_max}] m",
            )
        if max(abs(self.spine[0]), abs(self.spine[1])) > limits.spine_max:
            raise ConfigError(
                "action ranges",
                "spine",
                f"{self.spine} is outside the command limit ±{limits.spine_max} rad",
            )


def scale_action(action: np.ndarray, ranges: ActionRanges) -> LocomotionCommand:
    """Map a normalized action in [-1, 1]^3 (clipped; NaN as 0) to the command inside ``ranges``."""
    return _scale(action, ranges.low.tolist(), ranges.high.tolist())


def _scale(action: np.ndarray, lo: list[float], hi: list[float]) -> LocomotionCommand:
    """:func:`scale_action` with the ranges' bounds as lists of floats."""
    v = []
    # Per component in floats: the same arithmetic as clipping and scaling the array, without
    # the temporaries (one call per env step).
    for k, x in enumerate(np.asarray(action, dtype=float).tolist()):
        a = 0.0 if x != x else min(max(x, -1.0), 1.0)
        v.append(lo[k] + 0.5 * (a + 1.0) * (hi[k] - lo[k]))
    return LocomotionCommand(v[0], v[1], v[2])


@dataclass(frozen=True)
class EpisodeConfig:
    """How training episodes are drawn and scored (the paper's straight paths, randomized)."""

    start_offset_m: float = bounded(0.3, 0.0, 2.0)  # lateral start offset ~ U(-v, v)
    start_yaw_rad: float = bounded(0.3, 0.0, 3.2)  # start heading error ~ U(-v, v)
    path_length_m: list[float] = field(
        default_factory=lambda: [1.5, 3.0], metadata={"lo": 0.2, "hi": 100.0}
    )
    random_direction: bool = True  # path heading ~ U(-pi, pi); otherwise +x
    # straight: the paper's straight lines (above); generated: offboard/path_generator.py's
    # families drawn per episode from the env's generator, with its curriculum.
    paths: str = choice("straight", ("straight", "generated"))
    generator: PathGeneratorConfig = field(default_factory=PathGeneratorConfig)
    max_steps: int = bounded(600, 1, 100000)  # truncation (control periods)
    # Eq. 7 is multiplied by reward_scale; a fall or corridor exit costs failure_penalty once,
    # several times what recovering from the worst start costs (about 30 with lateral_weight 8:
    # 0.3 m off for ~40 steps), so ending the negative reward stream early never pays.
    reward_scale: float = bounded(1.0, 1e-6, 1e6)
    failure_penalty: float = bounded(200.0, 0.0, 1e6)


class SalamanderPathEnv(gym.Env):
    """Path following on the lockstep MuJoCo robot; observation as the offboard planner builds it."""

    metadata = {"render_modes": []}  # noqa: RUF012 - gymnasium convention

    def __init__(
        self,
        cfg: SimulatedOffboardConfig | None = None,
        integral: bool = True,
        randomize: DomainRandomization = NOMINAL,
        seed: int = 0,
        path_spec: str = "straight",
        episode: EpisodeConfig | None = None,
        actions: ActionRanges | None = None,
        robot: str = "salamander",
    ) -> None:
        if cfg is None:
            from offboard.simulated_config import load_simulated_config

            cfg = load_simulated_config()
        self.cfg = cfg
        self.integral = bool(integral)
        self.randomization = randomize
        self.path_spec = path_spec
        self.episode = episode if episode is not None else EpisodeConfig()
        self.actions = actions if actions is not None else ActionRanges()
        self.sim = LockstepRobot(robot, seed=seed)
        self.actions.check_inside(self.sim.controller.limits)
        self._bounds = (self.actions.policy_low.tolist(), self.actions.policy_high.tolist())
        self._box = (self.actions.low.tolist(), self.actions.high.tolist())
        self.prior: Controller | None = None
        if self.actions.prior != NO_PRIOR:
            name = self.actions.prior
            self.prior = prior_controller(
                name, cfg.controllers.section(name), self.sim.controller.limits
            )
        self._rng = np.random.default_rng(seed)
        self._episodes = 0  # the curriculum's clock
        self._fixed_path = None if path_spec == "straight" else self._named_path(path_spec)
        obs_cfg = replace(cfg.highlevel.observation, integral=self.integral)
        n_obs = observation_size(obs_cfg, cfg.highlevel.window.n)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.agent = AgentController(self.sim.controller.limits)
        self.loop: HighLevelLoop | None = None
        self._result: StepResult | None = None
        self.steps = 0
        self._obs = np.zeros(n_obs, np.float32)

    def _named_path(self, spec: str) -> Path2D:
        hl = self.cfg.highlevel
        return make_path(spec, hl.path.spacing, hl.path)

    def _straight(self) -> Path2D:
        hl, ep, rng = self.cfg.highlevel, self.episode, self._rng
        length = float(rng.uniform(*ep.path_length_m))
        base = make_path("straight", hl.path.spacing, replace(hl.path, straight_length=length))
        yaw = float(rng.uniform(-math.pi, math.pi)) if ep.random_direction else 0.0
        c, s = math.cos(yaw), math.sin(yaw)
        pts = base.points @ np.array(((c, s), (-s, c)))
        return Path2D(pts, name="straight", start_yaw=yaw)

    def _episode_path(self) -> Path2D:
        ep = self.episode
        self._episodes += 1
        if ep.paths == "straight":
            return self._straight()
        spacing = self.cfg.highlevel.path.spacing
        return sample_path(
            self._rng, ep.generator, spacing, self._episodes - 1, ep.random_direction
        )

    def _start(self, path: Path2D) -> Pose2D:
        ep, rng = self.episode, self._rng
        d = float(rng.uniform(-ep.start_offset_m, ep.start_offset_m))
        dyaw = float(rng.uniform(-ep.start_yaw_rad, ep.start_yaw_rad))
        return start_beside(path, d, dyaw)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        """New episode: path, start pose, dynamics and mocap drawn; stand until the first pose."""
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        path = self._fixed_path if self._fixed_path is not None else self._episode_path()
        mocap_cfg = sample_mocap(self.cfg.sim_mocap, self.randomization, self._rng)
        mocap = MocapMock(mocap_cfg, np.random.default_rng(self._rng.integers(2**32)))
        if self.prior is not None:
            self.prior.reset()
        highlevel = HighLevelStep.from_config(path, self.agent, self.cfg, 1, self.integral)
        apply_dynamics(self.sim.driver, self.randomization, self._rng)
        self.loop = HighLevelLoop(self.sim, highlevel, mocap)
        self.loop.reset(self._start(path))
        self.steps = 0
        res = None
        for _ in range(FIRST_POSE_PERIODS):
            self.loop.advance(STOP)
            res = self.loop.step()
            if res.tracking is not None:
                break
        if res is None or res.tracking is None:
            raise RuntimeError(
                f"no mocap pose within {FIRST_POSE_PERIODS} control periods; "
                "lower sim_mocap.latency_s or dropout_prob"
            )
        self._result = res
        self._obs = res.tracking.observation
        return self._obs.copy(), {"path_index": res.tracking.index}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Walk one control period with the scaled action; reward eq. 7 (scaled), failure penalty."""
        cmd = self.command_for(action)
        return self.finish_step(self.loop.advance(cmd))

    def command_for(self, action: np.ndarray) -> LocomotionCommand:
        """The locomotion command of a step's action (the first half of :meth:`step`): the
        scaled action, or STOP while the high-level step's verdict stops the robot."""
        if self.loop is None or self._result is None:
            raise RuntimeError("call reset() before step()")
        cmd = _scale(action, *self._bounds)
        if self.prior is not None:
            inp = self.agent.last_input
            # Walking means this period's step decided, on the input its prior acts on.
            base = self.prior.act(inp) if inp is not None else STOP
            cmd = add_residual(base, (cmd.left, cmd.right, cmd.spine), *self._box)
        self.agent.command = cmd
        return cmd if self._result.walking else STOP

    def finish_step(self, failure: str | None) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Observation, reward and episode end after the period walked (the rest of :meth:`step`)."""
        ep = self.episode
        res = self.loop.step()
        self._result = res
        step = res.tracking
        self.steps += 1
        reward = ep.reward_scale * step.reward
        self._obs = step.observation
        terminated = False
        reason = ""
        verdict = res.verdict
        if failure is not None:
            terminated, reason = True, failure
            reward -= ep.failure_penalty
        elif verdict.latched and verdict.cause == COMPLETE:
            terminated, reason = True, "completed"
        elif verdict.latched:
            terminated, reason = True, FAILURES.get(verdict.cause, verdict.reason)
            reward -= ep.failure_penalty
        truncated = not terminated and self.steps >= ep.max_steps
        info = {
            "cross_track_m": float(self.loop.path.cross_track(self.loop.last_xy)),
            "path_index": step.index,
            "reason": reason or ("timeout" if truncated else ""),
            "is_success": reason == "completed",
        }
        return self._obs.copy(), float(reward), terminated, truncated, info

    def close(self) -> None:
        """Close the simulated robot."""
        self.sim.close()
