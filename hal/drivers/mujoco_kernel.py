"""The lockstep driver's control periods as one compiled call (numba), when numba is installed.

:func:`run` does for each row of targets what a ``write_targets`` does in lockstep mode: the
driver's clamp (the arithmetic of :func:`hal.clamp_kernel.limit`), the miscalibration mapping,
the command delay line, the period's physics steps and the divergence check; and, where asked,
the trunk site's pose after the period, and for a recorded walk the state after each period
(:func:`state_views` finds the mjData fields that takes). It calls MuJoCo's C ``mj_step`` and
``mj_kinematics`` directly (on the model and data the Python bindings own), without the GIL, so
the ticks cost what their physics costs and simulation threads step in parallel. The Python
path of :class:`~hal.drivers.mujoco_physics.Simulation` stays the reference and the fallback.

A MuJoCo fatal error (``mju_error``, e.g. an exhausted arena) cannot become a Python exception
on this path: the process stops with MuJoCo's message.
"""

from __future__ import annotations

import ctypes
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

from hal import compiled


def _mujoco_library() -> Path | None:
    """The MuJoCo shared library the Python bindings load (beside their package), if found."""
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        return None
    libs = sorted(Path(next(iter(spec.submodule_search_locations))).glob("libmujoco.so*"))
    return libs[0] if libs else None


#: The library whose ``mj_step`` :func:`run` calls (None: not found; the Python path runs).
LIBRARY = _mujoco_library()
#: Whether the compiled path can be used in this environment.
AVAILABLE = compiled.AVAILABLE and LIBRARY is not None

#: What :func:`run` returns as its status, with the rows it completed.
OK, REFUSED, DIVERGED, RING_FULL = range(4)

# Resolved by load(): the compiled clamp and MuJoCo's C functions, as run() calls them.
_clamp: Any = None
_mj_step: Any = None
_mj_kinematics: Any = None
_mju_mat2quat: Any = None
_loaded = False


def load() -> None:
    """Compile :func:`run` (or load it from numba's on-disk cache); first call only.

    MuJoCo's C functions are linked by name from the library the Python bindings loaded, so the
    cached machine code holds no addresses of this process.
    """
    global _loaded
    if _loaded:
        return
    import llvmlite.binding
    import mujoco
    from numba import types

    from hal import clamp_kernel

    if LIBRARY is None:
        raise ImportError(f"no libmujoco.so beside {mujoco.__file__}")
    llvmlite.binding.load_library_permanently(str(LIBRARY))
    signature = types.void(types.voidptr, types.voidptr)
    clamp_kernel.load()
    g = globals()
    g["_clamp"] = clamp_kernel.limit
    g["_mj_step"] = types.ExternalFunction("mj_step", signature)
    g["_mj_kinematics"] = types.ExternalFunction("mj_kinematics", signature)
    g["_mju_mat2quat"] = types.ExternalFunction("mju_mat2Quat", signature)
    compiled.compile_functions(g, ("_record_state", "_copy_trunk", "run"))
    _loaded = True


def run(
    model,
    data,
    targets,
    previous,
    clamp,
    dt,
    max_abs,
    sent,
    flags,
    counts,
    identity,
    direction,
    offset,
    ctrl,
    actuator_ids,
    due,
    queued,
    ring,
    latency_steps,
    substeps,
    warn,
    warn_idx,
    read,
    site_xpos,
    site_xmat,
    trunk_xpos,
    trunk_xmat,
    record,
    source,
):
    """Rows of ``targets`` (n, joints) from row ``ring[3]`` on, one period each; returns
    ``(status, rows done)``.

    ``clamp`` (3, joints): lower, upper and max speed; ``flags`` (2, joints) scratch for the
    position and rate flags; ``counts`` (3, joints) adds, per joint, position clamps, rate
    clamps and writes with either. ``ring`` (4,) int64: the delay line's head, count and physics
    step, then the next row; ``due`` / ``queued`` the delay line's ring. ``warn`` the data's
    warning counters, ``warn_idx`` the ones that mean divergence. ``site_xpos`` / ``site_xmat``:
    the trunk site's rows of the data, copied into row i of ``trunk_xpos`` / ``trunk_xmat``
    after row i when ``read[i]`` (from the next physics step, which computes the kinematics of
    the state it starts from; mj_kinematics when no step follows in this call).

    ``record`` (first row, times, sites, trunk rotations and quaternions, CoMs, contacts,
    contact period) receives after row i, in its row ``first + i``, what
    ``Simulation.record`` stores (nothing when its times are empty); ``source`` holds the live
    views it copies from (:func:`state_views`), the legs' table of geom pairs and the timestep.
    """
    limit, step_fn, kinematics_fn = _clamp, _mj_step, _mj_kinematics
    n, nj = targets.shape
    cap = due.shape[0]
    head, count, step = ring[0], ring[1], ring[2]
    true = sent[0].copy()
    i = ring[3]
    status = 0
    pending = -1  # a row whose trunk pose is read from the next physics step's kinematics
    while i < n:
        if latency_steps > 0 and count == cap:
            status = 3
            break
        prev = previous if i == 0 else sent[i - 1]
        changed = limit(
            targets[i], prev, clamp[0], clamp[1], clamp[2], dt, max_abs, sent[i], flags[0], flags[1]
        )
        if changed < 0:
            status = 1
            break
        if changed > 0:
            for j in range(nj):
                counts[0, j] += flags[0, j]
                counts[1, j] += flags[1, j]
                counts[2, j] += 1 if flags[0, j] or flags[1, j] else 0
        for j in range(nj):
            true[j] = sent[i, j] if identity else direction[j] * (sent[i, j] - offset[j])
        if latency_steps == 0:
            for j in range(nj):
                ctrl[actuator_ids[j]] = true[j]
        else:
            k = (head + count) % cap
            due[k] = step + latency_steps
            for j in range(nj):
                queued[k, j] = true[j]
            count += 1
        remaining = substeps
        while remaining > 0:
            while count > 0 and due[head] <= step:
                for j in range(nj):
                    ctrl[actuator_ids[j]] = queued[head, j]
                head = (head + 1) % cap
                count -= 1
            chunk = min(remaining, due[head] - step) if count > 0 else remaining
            for _ in range(chunk):
                step_fn(model, data)
                if pending >= 0:
                    # mj_step computed the kinematics of the state it started from, the one
                    # the pending row ended in: the pose mj_kinematics would give, for free.
                    _copy_trunk(site_xpos, site_xmat, trunk_xpos, trunk_xmat, pending)
                    pending = -1
            step += chunk
            remaining -= chunk
        i += 1
        if warn[warn_idx[0]] or warn[warn_idx[1]] or warn[warn_idx[2]]:
            status = 2
            break
        if record[1].shape[0] > 0:
            _record_state(record, source, i - 1)
        if read[i - 1]:
            pending = i - 1
    if pending >= 0:
        kinematics_fn(model, data)
        _copy_trunk(site_xpos, site_xmat, trunk_xpos, trunk_xmat, pending)
    ring[0], ring[1], ring[2], ring[3] = head, count, step, i
    return status, i


def _copy_trunk(site_xpos, site_xmat, trunk_xpos, trunk_xmat, row):
    for j in range(3):
        trunk_xpos[row, j] = site_xpos[j]
    for j in range(9):
        trunk_xmat[row, j] = site_xmat[j]


def _record_state(record, source, i):
    """The state after row ``i`` into the record (the arithmetic of ``Simulation.record``)."""
    first, times, sites, xmats, quats, coms, contacts, every = record
    site_xpos, xmat, com, time, ncon, geoms, pair_leg, ngeom, timestep = source
    r = first + i
    # mj_step left the positions of its last step's start: a timestep before data.time.
    times[r] = time[0] - timestep
    for s in range(site_xpos.shape[0]):
        for j in range(3):
            sites[r, s, j] = site_xpos[s, j]
    for j in range(9):
        xmats[r, j] = xmat[j]
    _mju_mat2quat(quats[r].ctypes.data, xmat.ctypes.data)
    for j in range(3):
        coms[r, j] = com[j]
    if r % every == 0:
        touching = contacts[r // every]
        touching[:] = False
        for c in range(ncon[0]):
            g0, g1 = geoms[c, 0], geoms[c, 1]
            # Flex contacts have -1; the bounds keep the table lookup safe whatever the array.
            if 0 <= g0 < ngeom and 0 <= g1 < ngeom:
                leg = pair_leg[g0 * ngeom + g1]
                if leg >= 0:
                    touching[leg] = True


def state_views(data: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Live views of the mjData fields :func:`run` records that the bindings give only as
    copies: ``ncon`` (1,) int32, ``time`` (1,) float64, and the contacts' geom pairs (rows,
    2) int32. None when they cannot be located and checked in this MuJoCo build (then a
    recorded walk runs tick by tick).

    They are found beside fields the bindings do give as views (the count fields follow the
    timer statistics in mjData; MuJoCo keeps the contacts at the start of its arena, which
    never moves) and checked against the bindings' values. ``data`` must be in a state with
    contacts; the views are valid while ``data`` lives.
    """
    timer = data.timer.duration
    counts_at = timer.__array_interface__["data"][0] + timer.strides[0] * timer.shape[0]
    counts = _view(counts_at, ctypes.c_int32, 5)
    if data.ncon == 0 or counts.tolist() != [data.ncon, data.ne, data.nf, data.nl, data.nefc]:
        return None
    # The time field lies a few counters further on: find it by a value it cannot hold by
    # chance, then put the time back.
    saved, data.time = data.time, 2.0**-7 + 12345.0
    try:
        doubles = _view(counts_at, ctypes.c_double, 32)
        found = np.flatnonzero(doubles == data.time)
    finally:
        data.time = saved
    if found.size != 1:
        return None
    time = _view(counts_at + 8 * int(found[0]), ctypes.c_double, 1)
    geom = data.contact.geom
    stride = geom.strides[0]
    if stride % 4 or geom.strides[1] != 4:
        return None
    rows = data.narena // stride - 1  # every contact the arena can hold
    words = _view(geom.__array_interface__["data"][0], ctypes.c_int32, rows * (stride // 4))
    return counts[:1], time, words.reshape(rows, stride // 4)[:, :2]


def contacts_address(data: Any) -> int | None:
    """Where the contacts' geom pairs start now (None without contacts): the check that the
    array :func:`state_views` found has not moved."""
    return data.contact.geom.__array_interface__["data"][0] if data.ncon else None


def _view(address: int, ctype: Any, count: int) -> np.ndarray:
    return np.ctypeslib.as_array((ctype * count).from_address(address))
