"""Hand-offs between simulation lanes: each lane takes its work from a counter its thread polls
without the GIL before it blocks, or the waiting thread runs it itself.

A thread pool's hand-off (a queue, a future, two wake-ups) costs a fraction of a millisecond a
control period on a virtual machine (docs/training.md), and a core woken from idle runs the next
period slower than one that kept running. :class:`Lanes` keeps
each lane's thread polling a counter in compiled code that holds no GIL, yielding the core to
anything runnable, for a bounded number of polls; only then does it block on an event. The
thread that waits for the round runs itself every lane no thread has taken yet: when nothing
ran between the start and the wait (no learner's update to overlap), the first lane has no
hand-off at all.
Without numba the polls are skipped and the hand-off is a plain event.

:func:`publish` and :func:`poll` are the same hand-off on counters in shared memory, between
processes (:class:`offboard.training.vec_env.WorkerVecEnv`), where a pipe's wake-up is what the
polling saves: a fence orders the data written before a counter is published against the reads
after it is seen, on any CPU.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hal import compiled

#: Whether the polling hand-off can be used (numba is imported only when Lanes start).
AVAILABLE = compiled.AVAILABLE

#: Polls before a waiting thread blocks; each is one sched_yield (~1 us), so about 2 ms.
SPIN_POLLS = 2000

# Resolved by _load(): libc's sched_yield and a memory fence, as the compiled functions call them.
_sched_yield: Any = None
_fence: Any = None
_loaded = False


def _poll(counters, k, value, polls):
    """Whether ``counters[k]`` reached ``value`` within ``polls`` polls, each yielding the core.

    The external call in the loop also keeps the compiler from hoisting the counter's load out
    of it: another thread writes the counter.
    """
    n = 0
    while counters[k] < value:
        if n >= polls:
            return False
        _sched_yield()
        n += 1
    _fence()
    return True


def _publish(counters, k, value):
    """``counters[k] = value`` after every write before it is visible."""
    _fence()
    counters[k] = value
    _fence()


def _fence_intrinsic():
    from numba import types
    from numba.core.extending import intrinsic

    @intrinsic
    def fence(typingctx):
        def codegen(context, builder, signature, args):
            builder.fence("seq_cst")
            return context.get_dummy_value()

        return types.void(), codegen

    return fence


def _load() -> bool:
    """Compile :func:`_poll` (first call only); False when numba is not installed."""
    global _loaded
    if _loaded or not AVAILABLE:
        return _loaded
    from numba import types

    g = globals()
    g["_sched_yield"] = types.ExternalFunction("sched_yield", types.int32())
    g["_fence"] = _fence_intrinsic()
    compiled.compile_functions(g, ("_poll", "_publish"))
    _loaded = True
    return True


def poll(counters: np.ndarray, k: int, value: int, polls: int = SPIN_POLLS) -> bool:
    """Whether int64 ``counters[k]`` reached ``value`` within ``polls`` polls of about 1 us
    (without numba: whether it has now)."""
    if _load():
        return bool(_poll(counters, k, value, polls))
    return bool(counters[k] >= value)


def publish(counters: np.ndarray, k: int, value: int) -> None:
    """Set int64 ``counters[k]`` to ``value`` once everything written before is visible."""
    if _load():
        _publish(counters, k, value)
    else:
        counters[k] = value


class Lanes:
    """Run ``len(work)`` callables once per :meth:`start` / :meth:`wait` round, each lane on its
    own persistent thread from :meth:`start` on; :meth:`wait` runs on the caller's thread every
    lane whose thread has not taken it yet, then waits for the others."""

    def __init__(self, work: Sequence[Callable[[], Any]], name: str = "lane") -> None:
        self._work = list(work)
        self._spin = _load()
        n = len(self._work)
        self._go = np.zeros(n, dtype=np.int64)  # round each lane may run
        self._done = np.zeros(n, dtype=np.int64)  # round each lane finished
        self._claimed = [0] * n  # round each lane was taken for, by its thread or the caller
        self._claim = threading.Lock()
        self._round = 0
        self._waited = 0
        self._results: list[Any] = [None] * n
        self._errors: list[BaseException | None] = [None] * n
        self._wake = [threading.Event() for _ in range(n)]
        self._finished = [threading.Event() for _ in range(n)]
        self._closing = False
        self._threads = [
            threading.Thread(target=self._serve, args=(k,), name=f"{name}-{k}", daemon=True)
            for k in range(n)
        ]
        for t in self._threads:
            t.start()

    def _await(
        self, counters: np.ndarray, k: int, value: int, event: threading.Event, spin: bool = True
    ) -> None:
        while counters[k] < value and not self._closing:
            if spin and self._spin and _poll(counters, k, value, SPIN_POLLS):
                return
            event.wait(0.05)
            event.clear()

    def _take(self, k: int, round_: int) -> bool:
        with self._claim:
            if self._claimed[k] >= round_:
                return False
            self._claimed[k] = round_
            return True

    def _serve(self, k: int) -> None:
        seen = 0
        while True:
            # The first lane's thread blocks instead: the caller takes that lane itself when
            # nothing runs between start() and wait(), and a thread polling beside it would
            # only take a core from the lanes that run.
            self._await(self._go, k, seen + 1, self._wake[k], spin=k > 0)
            if self._closing:
                return
            seen = int(self._go[k])
            if self._take(k, seen):
                self._run(k, seen)

    def _run(self, k: int, round_: int) -> None:
        try:
            self._results[k] = self._work[k]()
            self._errors[k] = None
        except BaseException as exc:  # handed to the caller of wait(), which re-raises it
            self._results[k] = None
            self._errors[k] = exc
        self._done[k] = round_
        self._finished[k].set()

    def start(self) -> None:
        """Let every lane run this round's work."""
        if self._waited != self._round:
            raise RuntimeError("Lanes.start() before the last round's wait()")
        self._round += 1
        self._go[:] = self._round
        for ev in self._wake:
            ev.set()

    def wait(self) -> list[Any]:
        """Run here the lanes no thread has taken, wait for the others; the results in lane
        order. The first lane's exception, else the next one's, is raised once every lane has
        finished."""
        r = self._round
        if self._waited == r:
            raise RuntimeError("Lanes.wait() without a start() for this round")
        self._waited = r
        for k in range(len(self._work)):
            if self._take(k, r):
                self._run(k, r)
        for k in range(len(self._work)):
            self._await(self._done, k, r, self._finished[k])
        for exc in self._errors:
            if exc is not None:
                raise exc
        return list(self._results)

    def close(self) -> None:
        """Stop the threads (a lane still running finishes its work first)."""
        self._closing = True
        for ev in self._wake:
            ev.set()
        for t in self._threads:
            t.join()
