"""BatchedPathVecEnv: N envs in one process give the transitions of N single envs, same seeds."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from offboard.simulated_config import load_simulated_config
from offboard.training.env import EpisodeConfig, SalamanderPathEnv
from offboard.training.randomization import SHIPPED
from offboard.training.vec_env import BatchedPathVecEnv, WorkerVecEnv, _lanes

# Short episodes, so the run crosses several ends of episode (truncation and auto-reset).
SHORT = EpisodeConfig(path_length_m=[0.4, 0.6], max_steps=6)
SEEDS = (11, 12, 13)
STEPS = 15


def make(seed: int) -> SalamanderPathEnv:
    return SalamanderPathEnv(
        load_simulated_config(), integral=True, randomize=SHIPPED, seed=seed, episode=SHORT
    )


def actions(steps: int, n: int) -> np.ndarray:
    return np.random.default_rng(5).uniform(-1.0, 1.0, (steps, n, 3)).astype(np.float32)


def single_env_transitions(seed: int, acts: np.ndarray, infos: list | None = None) -> list[tuple]:
    env = make(seed)
    try:
        obs, _ = env.reset()
        out = []
        for a in acts:
            obs, rew, terminated, truncated, info = env.step(a)
            done = terminated or truncated
            out.append((obs, rew, done))
            if infos is not None:
                infos.append({**info, "TimeLimit.truncated": truncated and not terminated})
            if done:
                obs, _ = env.reset()
        return out
    finally:
        env.close()


def make_fns() -> list:
    return [lambda s=s: make(s) for s in SEEDS]


VEC_ENVS = {
    "one thread": lambda: BatchedPathVecEnv(make_fns(), threads=1),
    "two threads": lambda: BatchedPathVecEnv(make_fns(), threads=2),
    "two worker processes": lambda: WorkerVecEnv(make_fns(), workers=2),
}


@pytest.mark.parametrize("layout", sorted(VEC_ENVS))
def test_vectorised_env_gives_the_transitions_of_single_envs_with_the_same_seeds(layout):
    acts = actions(STEPS, len(SEEDS))
    venv = VEC_ENVS[layout]()
    try:
        venv.reset()
        got, got_infos = [], []
        for a in acts:
            obs, rew, done, infos = venv.step(a)
            # An ended episode's last observation is kept in its info; obs is the next episode's.
            last = [
                infos[i]["terminal_observation"] if done[i] else obs[i] for i in range(len(SEEDS))
            ]
            got.append((last, rew, done))
            got_infos.append(
                [{k: v for k, v in i.items() if k != "terminal_observation"} for i in infos]
            )
    finally:
        venv.close()
    for i, seed in enumerate(SEEDS):
        want_infos: list[dict] = []
        want = single_env_transitions(seed, acts[:, i], want_infos)
        assert any(done for _, _, done in want), "the run should cross an end of episode"
        for k, (obs, rew, done) in enumerate(want):
            np.testing.assert_array_equal(got[k][0][i], obs)
            assert got[k][1][i] == rew
            assert got[k][2][i] == done
            assert got_infos[k][i] == want_infos[k]


def test_worker_processes_answer_attribute_and_method_calls_for_the_envs_asked():
    venv = WorkerVecEnv(make_fns(), workers=2)
    try:
        assert venv.lanes == [(0, 2), (2, 3)]
        assert venv.get_attr("integral") == [True, True, True]
        venv.set_attr("integral", False, indices=[2])
        assert venv.get_attr("integral", indices=[1, 2]) == [True, False]
        assert venv.env_is_wrapped(type(venv), indices=0) == [False]
    finally:
        venv.close()
    venv.close()  # a second close is a no-op


def test_each_env_still_steps_on_its_own_after_joining_a_batch():
    acts = actions(4, 1)[:, 0]
    venv = BatchedPathVecEnv([lambda: make(21)], threads=1)
    try:
        env = venv.envs[0]
        env.reset()
        alone = [env.step(a)[0] for a in acts]
    finally:
        venv.close()
    want = single_env_transitions(21, acts)
    for got, (obs, _, _) in zip(alone, want, strict=True):
        np.testing.assert_array_equal(got, obs)


def test_envs_are_split_into_contiguous_lanes_one_per_thread():
    assert _lanes(5, 2) == [(0, 2), (2, 5)]
    assert _lanes(2, 8) == [(0, 1), (1, 2)]
    assert _lanes(3, 1) == [(0, 3)]


def test_a_monitor_wrapped_env_is_refused_with_the_fix_named():
    from stable_baselines3.common.monitor import Monitor

    with pytest.raises(TypeError, match="VecMonitor"):
        BatchedPathVecEnv([lambda: Monitor(make(1))], threads=1)


def test_the_batch_steps_each_env_through_the_high_level_step_once_per_period(monkeypatch):
    from offboard.step import HighLevelStep

    calls = []
    real = HighLevelStep.step

    def spy(self, *args, **kwargs):
        calls.append(self)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(HighLevelStep, "step", spy)
    venv = BatchedPathVecEnv([lambda s=s: make(s) for s in SEEDS[:2]], threads=1)
    try:
        venv.reset()
        steps = [e.loop.highlevel for e in venv.path_envs]
        before = len(calls)
        venv.step(np.zeros((2, 3), np.float32))
        stepped = calls[before:]
        # An env whose episode ended resets (and steps again until its first pose).
        assert all(s in stepped for s in steps)
        assert len(stepped) >= 2
    finally:
        venv.close()


def test_a_worker_that_cannot_build_its_env_is_reported_with_its_error():
    def broken() -> SalamanderPathEnv:
        return SalamanderPathEnv(load_simulated_config(), robot="no-such-robot")

    with pytest.raises(RuntimeError, match=r"(?s)failed during start-up.*no-such-robot"):
        WorkerVecEnv([lambda: make(11), broken], workers=2)


def test_a_worker_whose_step_fails_is_reported_with_its_error_and_the_rest_closes():
    venv = WorkerVecEnv(make_fns(), workers=2)
    try:
        venv.reset()
        venv.set_attr("loop", None, indices=[2])  # the worker's env now refuses to step
        with pytest.raises(RuntimeError, match=r"(?s)failed during step.*call reset\(\)"):
            venv.step(actions(1, len(SEEDS))[0])
    finally:
        venv.close()


def test_a_worker_killed_between_steps_is_reported_not_waited_for():
    venv = WorkerVecEnv(make_fns(), workers=2)
    try:
        venv.reset()
        worker = venv.processes[0]
        os.kill(worker.pid, signal.SIGKILL)
        worker.join(timeout=10)
        with pytest.raises(RuntimeError, match="a simulation worker exited during step"):
            venv.step(actions(1, len(SEEDS))[0])
    finally:
        venv.close()


def test_worker_lanes_that_slept_between_steps_wake_for_the_next_one():
    acts = actions(4, len(SEEDS))
    venv = WorkerVecEnv(make_fns(), workers=2)
    try:
        venv.reset()
        got = []
        for a in acts:
            time.sleep(0.2)  # past the polling: the worker sleeps on its pipe
            got.append(venv.step(a)[1])
    finally:
        venv.close()
    for i, seed in enumerate(SEEDS):
        want = [rew for _, rew, _ in single_env_transitions(seed, acts[:, i])]
        # The VecEnv's rewards are float32, as in DummyVecEnv.
        assert [r[i] for r in got] == [np.float32(w) for w in want]
