"""Many training envs in one process: one compiled controller call per tick for a lane of robots,
physics stepped by one thread per core (MuJoCo releases the GIL while it steps).

``BatchedPathVecEnv`` is a Stable-Baselines3 VecEnv over :class:`SalamanderPathEnv` instances.
The envs are split into contiguous lanes, one per thread; each lane walks its robots through the
control period together: per tick one batched kernel call for the lane's controllers
(:class:`ControllerBatch`), then each robot's clamped write and physics, then its mocap. With
one thread the lane is every robot. Each env keeps its own random streams and state, so the
transitions are those of the same envs stepped one by one with the same seeds.

``step_async`` starts the lanes and ``step_wait`` collects them, so work between the two (SAC's
updates, :mod:`offboard.training.overlap`) runs while the robots simulate.

More threads pay only where the physics outweighs the ticks' GIL-holding Python part and the
hand-overs between threads: on the shared 2-core development machine one thread was faster
(docs/training.md), which is what `salamander train --env-threads 1` uses.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from copy import deepcopy

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from offboard.training.env import SalamanderPathEnv
from onboard.locomotion.batch import ControllerBatch


def default_threads() -> int:
    """Simulation threads by default: one per core this process may run on."""
    return max(1, len(os.sched_getaffinity(0)))


def default_vec_envs() -> int:
    """Envs of a BatchedPathVecEnv by default: two per simulation thread, so each lane's
    controller call covers more than one robot."""
    return 2 * default_threads()


def _lanes(n: int, threads: int) -> list[tuple[int, int]]:
    bounds = np.linspace(0, n, min(threads, n) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(bounds) if b > a]


class BatchedPathVecEnv(DummyVecEnv):
    """N SalamanderPathEnv in one process, stepped in lanes on ``threads`` threads."""

    def __init__(
        self, env_fns: Sequence[Callable[[], SalamanderPathEnv]], threads: int | None = None
    ) -> None:
        super().__init__(list(env_fns))
        bad = [i for i, e in enumerate(self.envs) if not isinstance(e, SalamanderPathEnv)]
        if bad:
            raise TypeError(
                f"BatchedPathVecEnv steps SalamanderPathEnv instances; env {bad[0]} is "
                f"{type(self.envs[bad[0]]).__name__} (wrap the VecEnv in VecMonitor instead "
                "of each env in Monitor)"
            )
        self.path_envs: list[SalamanderPathEnv] = list(self.envs)  # type: ignore[arg-type]
        periods = {e.sim.period for e in self.path_envs}
        if len(periods) != 1:
            raise ValueError(f"envs of one batch must share the control rate, got {periods}")
        self.batch = ControllerBatch([e.sim.controller for e in self.path_envs])
        threads = default_threads() if threads is None else int(threads)
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        self.lanes = _lanes(self.num_envs, threads)
        self._pool = ThreadPoolExecutor(len(self.lanes), thread_name_prefix="sim-lane")
        self._pending: list[Future] = []

    def step_async(self, actions: np.ndarray) -> None:
        """Start every lane walking one control period with ``actions`` (N, 3)."""
        self.actions = actions
        cmds = [e.command_for(a) for e, a in zip(self.path_envs, actions, strict=True)]
        self._pending = [
            self._pool.submit(self._walk, lo, hi, cmds[lo:hi]) for lo, hi in self.lanes
        ]

    def _walk(self, lo: int, hi: int, cmds: list) -> list[tuple]:
        envs = self.path_envs[lo:hi]
        sims = [e.sim for e in envs]
        loops = [e.loop for e in envs]
        n_ll = loops[0].n_ll
        batch = self.batch
        for i in range(n_ll):
            targets = batch.step(lo, hi, [s.t for s in sims], cmds)
            for k, sim in enumerate(sims):
                sim.write(targets[k])
                loops[k].after_tick(i)
        return [e.finish_step(loop.end_period()) for e, loop in zip(envs, loops, strict=True)]

    def step_wait(self):  # -> VecEnvStepReturn
        """Collect the lanes; finished episodes reset as in DummyVecEnv (``terminal_observation``)."""
        pending, self._pending = self._pending, []
        results: list[tuple] = []
        error: BaseException | None = None
        for fut in pending:  # wait for every lane, even after one failed
            try:
                results.extend(fut.result())
            except Exception as exc:  # re-raised below, once no lane is running
                error = error or exc
        if error is not None:
            raise error
        for i, (obs, rew, terminated, truncated, info) in enumerate(results):
            self.buf_rews[i] = rew
            self.buf_dones[i] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[i]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = self.envs[i].reset()
            self.buf_infos[i] = info
            self._save_obs(i, obs)
        return (
            self._obs_from_buf(),
            np.copy(self.buf_rews),
            np.copy(self.buf_dones),
            deepcopy(self.buf_infos),
        )

    def close(self) -> None:
        """Stop the lane threads and close the envs."""
        for fut in self._pending:
            fut.cancel()
        self._pool.shutdown(wait=True)
        super().close()
