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

``step_async`` starts the lanes on their threads and ``step_wait`` walks on the calling thread
any lane no thread has taken yet, then collects the others
(:class:`offboard.training.handoff.Lanes`), so work between the two (SAC's updates,
:mod:`offboard.training.overlap`) runs while they simulate. A lane does all of its envs' step:
their commands, the plan, the walks, the high-level steps, the resets of finished episodes and
the writes into the VecEnv's buffers, so the caller's thread only starts and collects them.

``WorkerVecEnv`` runs the lanes but the first in worker processes instead, one lane per core by
default: each lane is a contiguous share of the envs as a one-thread ``BatchedPathVecEnv``, so no
GIL is shared between the lanes at all. A step is handed over through a block of shared memory
per worker (actions in; observations, rewards, dones and the plain infos out), the rare step on
which an episode ends through the worker's pipe.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing as mp
import os
import traceback
from collections.abc import Callable, Sequence
from multiprocessing import shared_memory
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from offboard.training import handoff
from offboard.training.env import SalamanderPathEnv
from offboard.training.handoff import Lanes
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
        self._threads = Lanes(
            [lambda lo=lo, hi=hi: self._walk(lo, hi) for lo, hi in self.lanes], name="sim-lane"
        )
        self._started = False

    def step_async(self, actions: np.ndarray) -> None:
        """Start every lane walking one control period with ``actions`` (N, 3); a lane no
        thread has taken by :meth:`step_wait` walks on the caller's thread there."""
        # A copy: the caller may reuse its array while the lanes read theirs.
        self.actions = np.array(actions)
        self._threads.start()
        self._started = True

    def _walk(self, lo: int, hi: int) -> None:
        """Envs ``lo:hi`` through one period: commands, one compiled plan for all of them, each
        robot's walk and high-level step, and its results into the buffers (a finished
        episode reset as DummyVecEnv does, ``terminal_observation`` in its info). The lanes
        write disjoint rows, so the caller only hands the buffers out."""
        envs = self.path_envs[lo:hi]
        cmds = [e.command_for(a) for e, a in zip(envs, self.actions[lo:hi], strict=True)]
        targets = self._plan(lo, hi, cmds, envs[0].loop.n_ll)
        for k, e in enumerate(envs):
            i = lo + k
            obs, rew, terminated, truncated, info = e.finish_step(e.loop.walk(targets[:, k]))
            self.buf_rews[i] = rew
            self.buf_dones[i] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[i]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = e.reset()
            self.buf_infos[i] = info
            self._save_obs(i, obs)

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
        if not self._started:
            raise RuntimeError("step_wait() without step_async()")
        self._started = False
        # Every lane has finished before a lane's exception is raised here.
        self._threads.wait()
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
        self._threads.close()
        super().close()


class _WorkerFailure(str):
    """A worker's traceback, sent in place of its answer."""


class _Wake(str):
    """Sent to a peer that went to sleep on the pipe, waiting for a step counter to move."""


# The int64 counters at the head of a worker's shared block: the step the learner asked for,
# the step the worker finished, whether the worker / the learner sleeps on the pipe, and
# whether the finished step's results come on the pipe (an episode ended: infos to send).
_GO, _DONE, _WORKER_SLEEPS, _LEARNER_SLEEPS, _PIPED = range(5)
_COUNTERS = 8
#: How long a sleeper waits on the pipe before it looks at the counters again (a backstop).
_SLEEP_S = 0.05


def _plain_info(cross_track_m: float, path_index: int) -> dict:
    """The info of a step on which no episode ended (SalamanderPathEnv.finish_step's keys, in
    its order, with the vec env's truncation flag): all a shared block carries of it."""
    return {
        "cross_track_m": cross_track_m,
        "path_index": path_index,
        "reason": "",
        "is_success": False,
        "TimeLimit.truncated": False,
    }


_PLAIN_KEYS = tuple(_plain_info(0.0, 0))


def _plain(info: dict) -> bool:
    """Whether ``info`` is a plain step's, so :func:`_plain_info` rebuilds it from the block."""
    return (
        tuple(info) == _PLAIN_KEYS
        and info["reason"] == ""
        and info["is_success"] is False
        and info["TimeLimit.truncated"] is False
    )


def _layout(n: int, act_dim: int, obs_shape: tuple, obs_dtype: Any) -> tuple[list, int]:
    """Fields (name, shape, dtype, byte offset) of a worker's shared block, and its size."""
    fields = [
        ("counters", (_COUNTERS,), np.int64),
        ("actions", (n, act_dim), np.float64),
        ("cross_track", (n,), np.float64),
        ("path_index", (n,), np.int64),
        ("rews", (n,), np.float32),  # DummyVecEnv's dtypes, so both paths return the same
        ("dones", (n,), np.bool_),
        ("obs", (n, *obs_shape), obs_dtype),
    ]
    out, offset = [], 0
    for name, shape, dtype in fields:
        dtype = np.dtype(dtype)
        offset = -(-offset // 8) * 8
        out.append((name, shape, dtype, offset))
        offset += int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    return out, offset


class _StepBlock:
    """One worker's step in shared memory: counters, actions in, results out (numpy views)."""

    def __init__(self, buf: memoryview, shape: tuple) -> None:
        for name, field_shape, dtype, offset in _layout(*shape)[0]:
            setattr(self, name, np.ndarray(field_shape, dtype, buffer=buf, offset=offset))


def _message(remote: Any, what: str) -> Any:
    """The worker's next message on ``remote``; its failure raised here, naming what was asked."""
    try:
        got = remote.recv()
    except EOFError:
        raise RuntimeError(f"a simulation worker exited during {what}") from None
    if isinstance(got, _WorkerFailure):
        raise RuntimeError(f"a simulation worker failed during {what}:\n{got}")
    return got


def _answer(remote: Any, what: str) -> Any:
    """The worker's answer on ``remote`` (wakes skipped); its failure raised here."""
    got = _message(remote, what)
    while isinstance(got, _Wake):
        got = _message(remote, what)
    return got


def _step_shared(venv: BatchedPathVecEnv, block: _StepBlock, remote: Any, seq: int) -> None:
    """Step the worker's envs with the block's actions; results into the block (or, when an
    episode ended, onto the pipe), then publish step ``seq`` as done."""
    venv.step_async(block.actions.copy())
    obs, rews, dones, infos = venv.step_wait()
    c = block.counters
    if all(_plain(info) for info in infos):
        block.obs[:] = obs
        block.rews[:] = rews
        block.dones[:] = dones
        block.cross_track[:] = [info["cross_track_m"] for info in infos]
        block.path_index[:] = [info["path_index"] for info in infos]
        c[_PIPED] = 0
        handoff.publish(c, _DONE, seq)
    else:
        c[_PIPED] = 1
        handoff.publish(c, _DONE, seq)
        remote.send((obs, rews, dones, infos))
    if c[_LEARNER_SLEEPS]:
        remote.send(_Wake())


def _handle(venv: BatchedPathVecEnv, cmd: str, data: Any) -> Any:
    """A lane's answer to request ``cmd`` of the learner (a step here goes by the pipe)."""
    if cmd == "step":
        venv.step_async(data)
        return venv.step_wait()
    if cmd == "reset":
        venv._seeds, venv._options = data
        return venv.reset(), venv.reset_infos
    if cmd == "spaces":
        return venv.observation_space, venv.action_space
    if cmd == "get_attr":
        return venv.get_attr(*data)
    if cmd == "set_attr":
        return venv.set_attr(*data)
    if cmd == "env_method":
        name, args, kwargs, indices = data
        return venv.env_method(name, *args, indices=indices, **kwargs)
    if cmd == "is_wrapped":
        return venv.env_is_wrapped(*data)
    raise ValueError(f"unknown worker command {cmd!r}")


class _LocalLane:
    """The lane the learner's process walks itself, behind the same requests as a worker's pipe."""

    def __init__(self, fns: Sequence[Callable[[], SalamanderPathEnv]]) -> None:
        self.venv = BatchedPathVecEnv(fns, threads=1)
        self._answers: list[Any] = []

    def send(self, request: tuple[str, Any]) -> None:
        cmd, data = request
        if cmd == "close":
            self.venv.close()
        elif cmd != "wake":
            self._answers.append(_handle(self.venv, cmd, data))

    def recv(self) -> Any:
        return self._answers.pop(0)

    def close(self) -> None:
        """Nothing to release: the lane's envs close on the "close" request."""


def _serve(
    remote: Any, parent: Any, fns: CloudpickleWrapper, block_name: str, shape: tuple
) -> None:
    """A worker process: its envs as one BatchedPathVecEnv on one thread, stepped through the
    shared block ``block_name`` (:class:`_StepBlock` of ``shape``), every other request over
    ``remote``."""
    parent.close()
    try:
        venv = BatchedPathVecEnv(fns.var, threads=1)
        shm = shared_memory.SharedMemory(name=block_name)
    except Exception:  # handed to the learner, which raises it with this traceback
        remote.send(_WorkerFailure(traceback.format_exc()))
        remote.close()
        return
    block: _StepBlock | None = _StepBlock(shm.buf, shape)
    seen, spin = 0, True
    remote.send(True)
    try:
        while True:
            if not remote.poll(0):
                c = block.counters
                if (spin and handoff.poll(c, _GO, seen + 1)) or c[_GO] > seen:
                    seen, spin = int(c[_GO]), True
                    _step_shared(venv, block, remote, seen)
                    continue
                # No step yet: sleep on the pipe, where the learner's wake (or a request) comes.
                handoff.publish(c, _WORKER_SLEEPS, 1)
                if c[_GO] <= seen:
                    remote.poll(_SLEEP_S)
                c[_WORKER_SLEEPS] = 0
                spin = False
                continue
            cmd, data = remote.recv()
            if cmd == "wake":
                continue
            if cmd == "close":
                break
            else:
                remote.send(_handle(venv, cmd, data))
    except (EOFError, BrokenPipeError):  # the parent went away
        pass
    except Exception:  # handed to the learner, which raises it with this traceback
        with contextlib.suppress(BrokenPipeError, OSError):
            remote.send(_WorkerFailure(traceback.format_exc()))
    finally:
        venv.close()
        remote.close()
        block = None
        shm.close()


class WorkerVecEnv(VecEnv):
    """N SalamanderPathEnv split into ``workers`` lanes (default: one per core), each a
    one-thread :class:`BatchedPathVecEnv`: the first in this process, walked while the others
    walk in worker processes; transitions as N single envs with the same seeds.

    A step is handed over in shared memory (:class:`_StepBlock`) with counters both sides poll
    before they sleep (:mod:`offboard.training.handoff`), every other request over a pipe.
    """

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
        self.remotes: list[Any] = []
        self.processes = []
        self.closed = False
        self.waiting = False
        self._shm: list[shared_memory.SharedMemory] = []
        self.blocks: list[_StepBlock] = []
        self._step = 0
        self._actions: np.ndarray | None = None
        try:
            lo, hi = self.lanes[0]
            self.local = _LocalLane(env_fns[lo:hi])
            self.remotes.append(self.local)
            obs_space, act_space = self.local.venv.observation_space, self.local.venv.action_space
            for lo, hi in self.lanes[1:]:
                # Created before the worker starts, so the worker shares this process's resource
                # tracker and this process alone unlinks the block.
                shape = (hi - lo, int(np.prod(act_space.shape)), obs_space.shape, obs_space.dtype)
                shm = shared_memory.SharedMemory(create=True, size=max(8, _layout(*shape)[1]))
                self._shm.append(shm)
                self.blocks.append(_StepBlock(shm.buf, shape))
                remote, work = ctx.Pipe()
                proc = ctx.Process(
                    target=_serve,
                    args=(work, remote, CloudpickleWrapper(list(env_fns[lo:hi])), shm.name, shape),
                    daemon=True,  # a crashed learner leaves no worker behind
                    name=f"sim-worker-{lo}",
                )
                proc.start()
                work.close()
                self.remotes.append(remote)
                self.processes.append(proc)
            for remote in self.remotes[1:]:
                _answer(remote, "start-up")
        except BaseException:
            self._stop()
            raise
        super().__init__(len(env_fns), obs_space, act_space)

    def _owners(self, indices: Any) -> list[tuple[int, list[int]]]:
        """(lane, its local env indices) for the global ``indices`` (None: all)."""
        wanted = self._get_indices(indices)
        out = []
        for w, (lo, hi) in enumerate(self.lanes):
            local = [i - lo for i in wanted if lo <= i < hi]
            if local:
                out.append((w, local))
        return out

    def step_async(self, actions: np.ndarray) -> None:
        """Hand each worker its envs' actions; they simulate until :meth:`step_wait`, which
        walks this process's lane."""
        self._step += 1
        for remote, block, (lo, hi) in zip(
            self.remotes[1:], self.blocks, self.lanes[1:], strict=True
        ):
            block.actions[:] = np.reshape(actions[lo:hi], block.actions.shape)
            handoff.publish(block.counters, _GO, self._step)
            if block.counters[_WORKER_SLEEPS]:
                with contextlib.suppress(BrokenPipeError, OSError):  # step_wait reports it
                    remote.send(("wake", None))
        lo, hi = self.lanes[0]
        self._actions = np.array(actions[lo:hi])
        self.waiting = True

    def _collect(self, remote: Any, block: _StepBlock) -> tuple:
        """One worker's results of the current step, once it has published them."""
        c, seq, piped = block.counters, self._step, None
        if not handoff.poll(c, _DONE, seq):
            while c[_DONE] < seq:
                handoff.publish(c, _LEARNER_SLEEPS, 1)
                if c[_DONE] < seq and remote.poll(_SLEEP_S):
                    got = _message(remote, "step")  # a worker's failure is raised here
                    if not isinstance(got, _Wake):
                        piped = got
                c[_LEARNER_SLEEPS] = 0
        if c[_PIPED]:
            return piped or _answer(remote, "step")
        infos = [
            _plain_info(x, i)
            for x, i in zip(block.cross_track.tolist(), block.path_index.tolist(), strict=True)
        ]
        return block.obs.copy(), block.rews.copy(), block.dones.copy(), infos

    def step_wait(self):  # -> VecEnvStepReturn
        """Walk this process's lane, then collect the workers' results; all in env order."""
        if not self.waiting or self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        self.waiting = False
        results: list[tuple] = []
        error: BaseException | None = None
        try:
            results.append(_handle(self.local.venv, "step", self._actions))
        except Exception as exc:  # raised once the workers have finished this step too
            error = exc
        for remote, block in zip(self.remotes[1:], self.blocks, strict=True):
            try:
                results.append(self._collect(remote, block))
            except Exception as exc:
                error = error or exc
        if error is not None:
            raise error
        obs = np.concatenate([r[0] for r in results])
        rews = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        return obs, rews, dones, infos

    def reset(self) -> np.ndarray:
        """Reset every env (with the seeds and options set by ``seed()`` / ``set_options()``)."""
        # The workers first: this process's lane resets while they do.
        for remote, (lo, hi) in reversed(list(zip(self.remotes, self.lanes, strict=True))):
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
            with contextlib.suppress(RuntimeError):
                self.step_wait()
        self._stop()

    def _stop(self) -> None:
        for remote in self.remotes:
            with contextlib.suppress(BrokenPipeError, OSError):
                remote.send(("close", None))
        for proc in self.processes:
            proc.join()
        for remote in self.remotes:
            remote.close()
        self.blocks = []
        for shm in self._shm:
            shm.close()
            with contextlib.suppress(FileNotFoundError):
                shm.unlink()
        self._shm = []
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
