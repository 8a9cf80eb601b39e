"""Overlap SAC's gradient steps with the env workers' simulation.

Stable-Baselines3 steps the envs, waits for them, then trains: with env processes the learner's
core idles while they simulate and they idle while it trains. ``OverlappedVecEnv`` sends the
actions to the workers, runs the update hook while they simulate, then collects their results.
The update then sees the replay buffer without the transition being simulated (it is stored right
after and sampled from the next update on); the number of updates per transition is unchanged.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper


class OverlappedVecEnv(VecEnvWrapper):
    """A VecEnv whose ``step`` runs ``during_step`` between sending actions and collecting results."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.during_step: Callable[[], None] | None = None

    def reset(self) -> np.ndarray:
        """Reset every env."""
        return self.venv.reset()

    def step_wait(self):  # -> VecEnvStepReturn
        """Collect the envs' results (the hook, if any, ran after the actions were sent)."""
        return self.venv.step_wait()

    def step(self, actions: np.ndarray):  # -> VecEnvStepReturn
        """Send ``actions``, run the hook while the envs simulate, return their results."""
        self.venv.step_async(actions)
        if self.during_step is not None:
            self.during_step()
        return self.venv.step_wait()


def overlap_updates(model, venv: OverlappedVecEnv) -> None:  # model: SAC
    """Move ``model``'s gradient steps into ``venv.step``: one per collected transition, as
    ``gradient_steps=-1`` would, from the same first step (``learning_starts``)."""
    n_envs = venv.num_envs
    model.gradient_steps = 0  # SB3's own update after collection is now done inside step()

    def update() -> None:
        # SB3 trains once num_timesteps (counted after this step) exceeds learning_starts.
        if model.num_timesteps + n_envs > model.learning_starts and model.replay_buffer.size() > 0:
            model.train(gradient_steps=n_envs, batch_size=model.batch_size)

    venv.during_step = update
