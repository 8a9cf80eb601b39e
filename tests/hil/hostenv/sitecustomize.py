"""Loaded by a child process whose PYTHONPATH starts here: emulate a different host.

``SALAMANDER_TEST_WALL_SHIFT_S``: this process's wall clock (``time.time``/``time.time_ns``) reads
that many seconds ahead (negative: behind); monotonic clocks and sleeps are untouched, as on a
host whose clock is simply set differently. ``SALAMANDER_TEST_WALL_STEP_S`` with
``SALAMANDER_TEST_WALL_STEP_FILE``: the wall clock steps by that much more once the file exists
(a clock set by hand, or an NTP step, while the process runs). ``SALAMANDER_TEST_RLIMIT_FSIZE``:
the largest file this process may write (bytes), as ``ulimit -f`` would set it.
"""

import os
import resource
import time

_shift = float(os.environ.get("SALAMANDER_TEST_WALL_SHIFT_S") or 0.0)
_step = float(os.environ.get("SALAMANDER_TEST_WALL_STEP_S") or 0.0)
_step_file = os.environ.get("SALAMANDER_TEST_WALL_STEP_FILE")
if _shift or (_step and _step_file):
    _time_ns = time.time_ns
    _stepped = [False]

    def _offset_ns() -> int:
        if _step_file and not _stepped[0] and os.path.exists(_step_file):
            _stepped[0] = True
        return round((_shift + (_step if _stepped[0] else 0.0)) * 1e9)

    time.time_ns = lambda: _time_ns() + _offset_ns()
    time.time = lambda: time.time_ns() / 1e9

_fsize = os.environ.get("SALAMANDER_TEST_RLIMIT_FSIZE")
if _fsize:
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(_fsize), int(_fsize)))
