"""Many training envs in one process: one compiled controller call per control period for a lane
of robots, physics stepped by one thread per core (without the GIL).

``BatchedPathVecEnv`` is a Stable-Baselines3 VecEnv over :class:`SalamanderPathEnv` instances.
The envs are split into contiguous lanes, one per thread; each lane walks its robots through the
control period together: one compiled call plans the period's controller ticks for all of the
lane's robots (the controllers are open loop, :func:`simulation.lockstep.plan_ticks`), then each
robot walks them, clamped writes, physics and trunk-pose reads in one compiled call that holds no
GIL (:mod:`hal.drivers.mujoco_kernel`), then its mocap takes the period's frames. With one
thread the lane is every robot. Each env keeps its own random streams and state, so the
transitions are those of the same envs stepped one by one with the same seeds.

``step_async`` starts the lanes and ``step_wait`` collects them, so work between the two (SAC's
updates, :mod:`offboard.training.overlap`) runs while the robots simulate.

``WorkerVecEnv`` runs the lanes in worker processes instead, one per core by default: each
worker holds its contiguous share of the envs as a one-thread ``BatchedPathVecEnv``, so no GIL
is shared between the lanes at all and each step costs one message per worker, not per env.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from offboard.training.env import SalamanderPathEnv
from onboard.locomotion import kernel
from onboard.locomotion.batch import ControllerBatch
from simulation.lockstep import plan_ticks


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
        loops = [e.loop for e in envs]
        targets = self._plan(lo, hi, cmds, loops[0].n_ll)
        return [
            e.finish_step(loop.walk(targets[:, k]))
            for k, (e, loop) in enumerate(zip(envs, loops, strict=True))
        ]

    def _plan(self, lo: int, hi: int, cmds: list, n: int) -> np.ndarray:
        """The next ``n`` controller targets (n, hi - lo, joints) of envs ``lo:hi`` holding
        ``cmds``: one compiled call for the lane's period (the controllers are open loop)."""
        envs, batch = self.path_envs[lo:hi], self.batch
        if not batch.compiled:
            return np.stack([e.sim.plan(c, n) for e, c in zip(envs, cmds, strict=True)], axis=1)
        ctrls = batch.controllers[lo:hi]
        for c, cmd in zip(ctrls, cmds, strict=True):
            c.load_command(cmd)
        targets = np.empty((n, hi - lo, batch.out.shape[1]))
        lane = (batch.t, batch.cmd, batch.state, batch.q, batch.err, batch.stance, batch.out)
        plan_ticks(
            (*(a[lo:hi] for a in lane), *batch._args),
            np.array([e.sim.ticks for e in envs]),
            envs[0].sim.period,
            n,
            targets,
        )
        for c in ctrls:
            c.invalidate_status()
        return targets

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
            # Each step's infos are fresh dicts (the envs build them), so handing out the list
            # shares nothing a later step changes: no deep copy needed.
            list(self.buf_infos),
        )

    def close(self) -> None:
        """Stop the lane threads and close the envs."""
        for fut in self._pending:
            fut.cancel()
        self._pool.shutdown(wait=True)
        super().close()


class _WorkerFailure(str):
    """A worker's traceback, sent in place of its answer."""


def _answer(remote: Any, what: str) -> Any:
    """The worker's answer on ``remote``; its failure raised here, naming what was asked."""
    try:
        got = remote.recv()
    except EOFError:
        raise RuntimeError(f"a simulation worker exited during {what}") from None
    if isinstance(got, _WorkerFailure):
        raise RuntimeError(f"a simulation worker failed during {what}:\n{got}")
    return got


def _serve(remote: Any, parent: Any, fns: CloudpickleWrapper) -> None:
    """A worker process: its envs as one BatchedPathVecEnv on one thread, driven over ``remote``."""
    parent.close()
    try:
        venv = BatchedPathVecEnv(fns.var, threads=1)
    except Exception:  # handed to the learner, which raises it with this traceback
        remote.send(_WorkerFailure(traceback.format_exc()))
        remote.close()
        return
    try:
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                venv.step_async(data)
                remote.send(venv.step_wait())
            elif cmd == "reset":
                venv._seeds, venv._options = data
                remote.send((venv.reset(), venv.reset_infos))
            elif cmd == "spaces":
                remote.send((venv.observation_space, venv.action_space))
            elif cmd == "get_attr":
                remote.send(venv.get_attr(*data))
            elif cmd == "set_attr":
                remote.send(venv.set_attr(*data))
            elif cmd == "env_method":
                name, args, kwargs, indices = data
                remote.send(venv.env_method(name, *args, indices=indices, **kwargs))
            elif cmd == "is_wrapped":
                remote.send(venv.env_is_wrapped(*data))
            elif cmd == "close":
                break
            else:
                raise ValueError(f"unknown worker command {cmd!r}")
    except EOFError:  # the parent went away
        pass
    except Exception:  # handed to the learner, which raises it with this traceback
        remote.send(_WorkerFailure(traceback.format_exc()))
    finally:
        venv.close()
        remote.close()


class WorkerVecEnv(VecEnv):
    """N SalamanderPathEnv split over ``workers`` processes (default: one per core), each a
    one-thread :class:`BatchedPathVecEnv` lane; transitions as N single envs with the same seeds."""

    def __init__(
        self,
        env_fns: Sequence[Callable[[], SalamanderPathEnv]],
        workers: int | None = None,
        start_method: str | None = None,
    ) -> None:
        workers = default_threads() if workers is None else int(workers)
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if not env_fns:
            raise ValueError("WorkerVecEnv needs at least one env")
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        if start_method == "forkserver":
            # The fork server imports the env's modules once; every worker, of this VecEnv and
            # of later ones in this process, then forks with them loaded.
            ctx.set_forkserver_preload([__name__, *(["numba"] if kernel.AVAILABLE else [])])
        self.lanes = _lanes(len(env_fns), workers)
        self.remotes, self.processes = [], []
        for lo, hi in self.lanes:
            remote, work = ctx.Pipe()
            proc = ctx.Process(
                target=_serve,
                args=(work, remote, CloudpickleWrapper(list(env_fns[lo:hi]))),
                daemon=True,  # a crashed learner leaves no worker behind
                name=f"sim-worker-{lo}",
            )
            proc.start()
            work.close()
            self.remotes.append(remote)
            self.processes.append(proc)
        self.closed = False
        self.waiting = False
        self.remotes[0].send(("spaces", None))
        try:
            obs_space, act_space = _answer(self.remotes[0], "start-up")
        except RuntimeError:
            self._stop()
            raise
        super().__init__(len(env_fns), obs_space, act_space)

    def _owners(self, indices: Any) -> list[tuple[int, list[int]]]:
        """(worker, its local env indices) for the global ``indices`` (None: all)."""
        wanted = self._get_indices(indices)
        out = []
        for w, (lo, hi) in enumerate(self.lanes):
            local = [i - lo for i in wanted if lo <= i < hi]
            if local:
                out.append((w, local))
        return out

    def step_async(self, actions: np.ndarray) -> None:
        """Send each worker its envs' actions; they simulate until :meth:`step_wait`."""
        for remote, (lo, hi) in zip(self.remotes, self.lanes, strict=True):
            remote.send(("step", actions[lo:hi]))
        self.waiting = True

    def step_wait(self):  # -> VecEnvStepReturn
        """Collect the workers' results in env order."""
        self.waiting = False
        results = [_answer(remote, "step") for remote in self.remotes]
        obs = np.concatenate([r[0] for r in results])
        rews = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        return obs, rews, dones, infos

    def reset(self) -> np.ndarray:
        """Reset every env (with the seeds and options set by ``seed()`` / ``set_options()``)."""
        for remote, (lo, hi) in zip(self.remotes, self.lanes, strict=True):
            remote.send(("reset", (self._seeds[lo:hi], self._options[lo:hi])))
        results = [_answer(remote, "reset") for remote in self.remotes]
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([obs for obs, _ in results])

    def close(self) -> None:
        """Stop the workers (their envs close); safe to call more than once."""
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                with contextlib.suppress(EOFError):
                    remote.recv()
        self._stop()

    def _stop(self) -> None:
        for remote in self.remotes:
            with contextlib.suppress(BrokenPipeError, OSError):
                remote.send(("close", None))
        for proc in self.processes:
            proc.join()
        for remote in self.remotes:
            remote.close()
        self.closed = True

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """Attribute of the envs at ``indices``."""
        out: list[Any] = []
        for w, local in self._owners(indices):
            self.remotes[w].send(("get_attr", (attr_name, local)))
            out.extend(_answer(self.remotes[w], f"get_attr({attr_name!r})"))
        return out

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the envs at ``indices``."""
        for w, local in self._owners(indices):
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
            _answer(self.remotes[w], f"set_attr({attr_name!r})")

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the envs at ``indices``."""
        out: list[Any] = []
        for w, local in self._owners(indices):
            self.remotes[w].send(("env_method", (method_name, method_args, method_kwargs, local)))
            out.extend(_answer(self.remotes[w], f"env_method({method_name!r})"))
        return out

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """Whether the envs at ``indices`` are wrapped in ``wrapper_class``."""
        out: list[bool] = []
        for w, local in self._owners(indices):
            self.remotes[w].send(("is_wrapped", (wrapper_class, local)))
            out.extend(_answer(self.remotes[w], "env_is_wrapped"))
        return out
