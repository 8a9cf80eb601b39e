"""Loaded by a child process whose PYTHONPATH starts here: emulate a different host.

``SALAMANDER_TEST_WALL_SHIFT_S``: this process's wall clock (``time.time``/``time.time_ns``) reads
that many seconds ahead (negative: behind); monotonic clocks and sleeps are untouched, as on a
host whose clock is simply set differently. ``SALAMANDER_TEST_RLIMIT_FSIZE``: the largest file
this process may write (bytes), as ``ulimit -f`` would set it.
"""

import os
import resource
import time

_shift = os.environ.get("SALAMANDER_TEST_WALL_SHIFT_S")
if _shift:
    _s = float(_shift)
    _ns = round(_s * 1e9)
    _time, _time_ns = time.time, time.time_ns
    time.time = lambda: _time() + _s
    time.time_ns = lambda: _time_ns() + _ns

_fsize = os.environ.get("SALAMANDER_TEST_RLIMIT_FSIZE")
if _fsize:
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(_fsize), int(_fsize)))
