"""The driver's per-write clamp as one compiled call (numba), when numba is installed.

Same arithmetic as :meth:`hal.clamp.JointClamp.limit`'s numpy path, which stays the reference and
the fallback: limits widened to the previous target, then the rate limit, fused into one interval
per joint. numba is imported by :func:`load` only, so a process without the ``fast`` extra, or one
that never writes targets, does not pay for it.
"""

from __future__ import annotations

from hal import compiled

#: Whether the compiled clamp can be used in this environment.
AVAILABLE = compiled.AVAILABLE

_loaded = False


def load() -> None:
    """Compile :func:`limit`, or load its machine code from numba's on-disk cache (first call)."""
    global _loaded
    if _loaded:
        return
    compiled.compile_functions(globals(), ("limit",))
    _loaded = True


def limit(targets, previous, lower, upper, max_speed, dt, max_abs, out, position, rate):
    """Clamp ``targets`` into ``out``; returns how many joints were changed (their flags set in
    ``position`` / ``rate``, the others cleared), or -1 without writing when a target is not
    finite or beyond ``max_abs`` (the caller names it)."""
    n = targets.shape[0]
    for i in range(n):
        if not abs(targets[i]) <= max_abs:
            return -1
    changed = 0
    for i in range(n):
        x = targets[i]
        p = previous[i]
        s = max_speed[i] * dt
        lim = min(max(x, min(lower[i], p)), max(upper[i], p))
        o = min(max(lim, p - s), p + s)
        out[i] = o
        position[i] = lim != x
        rate[i] = o != lim
        if o != x:
            changed += 1
    return changed
