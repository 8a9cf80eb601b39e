"""Several robots' controllers advanced by one compiled kernel call.

Each controller keeps its state in one row of the batch's arrays, so it still works on its own
(``step``, ``reset``, ``status``) and gives the same numbers either way: the kernel treats rows
independently. With the pure-Python tick the batch steps the controllers one by one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from onboard.locomotion import kernel
from onboard.locomotion.controller import LocomotionController
from wire.command import LocomotionCommand


def _same_args(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


class ControllerBatch:
    """Controllers of identical configuration whose ticks run as one call over a row range."""

    def __init__(self, controllers: Sequence[LocomotionController]) -> None:
        if not controllers:
            raise ValueError("a controller batch needs at least one controller")
        self.controllers = list(controllers)
        first = self.controllers[0]
        kinds = {c.kernel for c in self.controllers}
        if len(kinds) != 1:
            raise ValueError(f"controllers of one batch must share a tick kernel, got {kinds}")
        self.compiled = first.kernel == "compiled"
        n, joints = len(self.controllers), first._out.shape[1]
        self.t = np.zeros(n)
        self.cmd = np.zeros((n, 3))
        self.state = np.zeros((n, kernel.STATE_SIZE))
        self.q = np.zeros((n, 4, 4))
        self.err = np.zeros((n, 4))
        self.stance = np.ones((n, 4))
        self.out = np.zeros((n, joints))
        if self.compiled:
            for c in self.controllers[1:]:
                if not _same_args(c._compiled_args, first._compiled_args):
                    raise ValueError(
                        "controllers of one batch must share robot and locomotion config"
                    )
            self._args = first._compiled_args
            arrays = {
                "state": self.state,
                "q": self.q,
                "err": self.err,
                "stance": self.stance,
                "out": self.out,
                "t": self.t,
                "cmd": self.cmd,
            }
            for r, c in enumerate(self.controllers):
                c.bind({name: a[r : r + 1] for name, a in arrays.items()})

    def __len__(self) -> int:
        return len(self.controllers)

    def step(
        self, lo: int, hi: int, times: Sequence[float], cmds: Sequence[LocomotionCommand]
    ) -> np.ndarray:
        """Tick controllers ``lo:hi`` at ``times`` with ``cmds`` (one each); their targets
        (hi - lo, 19) as a view that the next step overwrites."""
        ctrls = self.controllers
        if not self.compiled:
            for r in range(lo, hi):
                self.out[r] = ctrls[r].step(times[r - lo], cmds[r - lo])
            return self.out[lo:hi]
        for r in range(lo, hi):
            ctrls[r].load_command(cmds[r - lo])
            self.t[r] = times[r - lo]
        kernel.tick(
            self.t[lo:hi],
            self.cmd[lo:hi],
            self.state[lo:hi],
            self.q[lo:hi],
            self.err[lo:hi],
            self.stance[lo:hi],
            self.out[lo:hi],
            *self._args,
        )
        for r in range(lo, hi):
            ctrls[r].invalidate_status()
        return self.out[lo:hi]
