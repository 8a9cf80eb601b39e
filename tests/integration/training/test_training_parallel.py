"""Training's parallel parts: env processes give single envs' transitions; updates overlap the
simulation; the periodic evaluation in a worker process gives the in-process results."""

from __future__ import annotations

import functools
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from offboard.simulated_config import load_simulated_config
from offboard.training.env import EpisodeConfig
from offboard.training.eval_worker import EvalWorker, InlineEval
from offboard.training.overlap import OverlappedVecEnv
from offboard.training.train import TrainOptions, _evaluator, _make_env

SHIPPED_POLICY = Path(__file__).resolve().parents[3] / "policies" / "sac-ic.onnx"


@pytest.mark.slow
def test_env_processes_give_the_transitions_of_single_envs_with_the_same_seeds() -> None:
    cfg = load_simulated_config()
    opts = TrainOptions(seed=3, episode=EpisodeConfig(path_length_m=[0.3, 0.4], max_steps=25))
    n = 2
    fns = [_make_env(cfg, opts, rank) for rank in range(n)]
    singles = [fn() for fn in fns]
    venv = OverlappedVecEnv(SubprocVecEnv(fns))
    try:
        obs = venv.reset()
        single_obs = [env.reset()[0] for env in singles]
        np.testing.assert_array_equal(obs, np.array(single_obs))
        rng = np.random.default_rng(0)
        for _ in range(60):  # several episodes: the vectorised env resets by itself
            actions = rng.uniform(-1.0, 1.0, (n, 3)).astype(np.float32)
            obs, rewards, dones, _infos = venv.step(actions)
            for r, env in enumerate(singles):
                o, reward, terminated, truncated, _ = env.step(actions[r])
                done = terminated or truncated
                if done:
                    o, _ = env.reset()
                assert dones[r] == done
                assert rewards[r] == reward
                np.testing.assert_array_equal(obs[r], o)
    finally:
        venv.close()
        for env in singles:
            env.close()


def test_the_update_hook_runs_after_the_actions_are_sent_and_before_the_results() -> None:
    calls: list[str] = []

    class Recording(DummyVecEnv):
        def step_async(self, actions):
            calls.append("send")
            super().step_async(actions)

        def step_wait(self):
            calls.append("collect")
            return super().step_wait()

    venv = OverlappedVecEnv(Recording([lambda: gym.make("Pendulum-v1")]))
    venv.during_step = lambda: calls.append("update")
    venv.reset()
    venv.step(np.zeros((1, 1), np.float32))
    assert calls == ["send", "update", "collect"]


@pytest.mark.slow
def test_the_evaluation_worker_returns_the_in_process_results_in_order() -> None:
    cfg = load_simulated_config()
    build = functools.partial(_evaluator, cfg, ("straight",))
    worker = EvalWorker(build)
    try:
        worker.submit(SHIPPED_POLICY, "first")
        worker.submit(SHIPPED_POLICY, "second")
        got = worker.drain()
    finally:
        worker.close()
    inline = InlineEval(build)
    inline.submit(SHIPPED_POLICY, "first")
    ((_, want),) = inline.drain()
    assert [tag for tag, _ in got] == ["first", "second"]
    for _, results in got:
        for key in ("completed", "rms_cross_track_m", "mean_cross_track_m", "duration_s"):
            assert results["straight"][key] == want["straight"][key]
