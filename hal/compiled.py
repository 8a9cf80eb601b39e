"""numba for every compiled kernel of the stack: whether it is installed, and one way to compile.

Each kernel module keeps its pure-Python functions as the reference and the fallback, and
compiles them with :func:`compile_functions` the first time it is used: numba costs ~0.4 s to
import, which a process that never runs a kernel should not pay. The compiled machine code is
cached on disk and runs without the GIL, so threads can step robots side by side.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Iterable
from typing import Any

#: Whether numba is installed (the ``fast`` extra); nothing is imported to find out.
AVAILABLE = importlib.util.find_spec("numba") is not None


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` compiled (cached on disk, without the GIL): the options every kernel uses."""
    import numba

    return numba.njit(cache=True, nogil=True)(fn)


def compile_functions(namespace: dict[str, Any], names: Iterable[str]) -> None:
    """Replace each function ``names`` of ``namespace`` (a module's globals) by its compiled form,
    in order, so compiled callers resolve the compiled callees by name."""
    for name in names:
        namespace[name] = jit(namespace[name])
