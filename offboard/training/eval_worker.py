"""The periodic evaluation in a worker process, so learning goes on while it runs.

The worker builds the nominal lockstep robot once and runs the validation scenarios on each ONNX
snapshot it is sent (onnxruntime only: no torch in the worker). Results come back in submission
order, each tagged with what the learner recorded when it sent the snapshot.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

_evaluate: Callable[[Path], dict[str, dict]] | None = None


def _init(build: Callable[[], Callable[[Path], dict[str, dict]]], learner: int) -> None:
    global _evaluate
    # A learner killed outright never shuts the pool down: leave with it instead of lingering.
    threading.Thread(target=_exit_with, args=(learner,), daemon=True).start()
    _evaluate = build()


def _exit_with(learner: int) -> None:
    while os.getppid() == learner:
        time.sleep(1.0)
    os._exit(0)


def _run(onnx_path: Path) -> dict[str, dict]:
    if _evaluate is None:
        raise RuntimeError("evaluation worker used before its initializer ran")
    return _evaluate(onnx_path)


class EvalWorker:
    """Runs ``build()``'s evaluator on ONNX snapshots in one spawned process."""

    def __init__(self, build: Callable[[], Callable[[Path], dict[str, dict]]]) -> None:
        # spawn, not fork: the learner holds torch threads that a forked child would inherit.
        ctx = multiprocessing.get_context("spawn")
        self._pool = ProcessPoolExecutor(
            1, mp_context=ctx, initializer=_init, initargs=(build, os.getpid())
        )
        self._pending: list[tuple[Any, Future]] = []

    def submit(self, onnx_path: Path, tag: Any) -> None:
        """Evaluate ``onnx_path`` (its content must not change until the result is back)."""
        self._pending.append((tag, self._pool.submit(_run, onnx_path)))

    def ready(self) -> list[tuple[Any, dict[str, dict]]]:
        """The results finished so far, oldest first (those behind an unfinished one wait)."""
        out = []
        while self._pending and self._pending[0][1].done():
            tag, fut = self._pending.pop(0)
            out.append((tag, fut.result()))
        return out

    def drain(self) -> list[tuple[Any, dict[str, dict]]]:
        """Wait for every submitted evaluation; their results, oldest first."""
        out = [(tag, fut.result()) for tag, fut in self._pending]
        self._pending.clear()
        return out

    def close(self) -> None:
        """Stop the worker (pending evaluations are abandoned)."""
        for _, fut in self._pending:
            fut.cancel()
        self._pending.clear()
        self._pool.shutdown(wait=True, cancel_futures=True)


class InlineEval:
    """The same interface, evaluating at once in this process (no worker)."""

    def __init__(self, build: Callable[[], Callable[[Path], dict[str, dict]]]) -> None:
        self._evaluate = build()
        self._done: list[tuple[Any, dict[str, dict]]] = []

    def submit(self, onnx_path: Path, tag: Any) -> None:
        """Evaluate ``onnx_path`` now."""
        self._done.append((tag, self._evaluate(onnx_path)))

    def ready(self) -> list[tuple[Any, dict[str, dict]]]:
        """The results not yet taken."""
        out, self._done = self._done, []
        return out

    def drain(self) -> list[tuple[Any, dict[str, dict]]]:
        """Same as :meth:`ready` (nothing is ever pending)."""
        return self.ready()

    def close(self) -> None:
        """Nothing to stop."""
