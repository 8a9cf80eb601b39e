"""The controller tick compiled with numba: ramp, gait, foot trajectories, leg FK, DLS IK, spine.

The same arithmetic, in the same order, as the pure-Python modules beside this one (gait.py,
spine.py, dls.py, ik.py, the controller's ramp); those stay the reference and the fallback when
numba is not installed. Leg forward kinematics evaluates the chain that ``LegKinematics.chain()``
reads from the MJCF instead of calling ``mj_kinematics``, so the whole tick is one call with no
Python objects in it. One call advances any number of robots (the leading axis of every state
array), which is how a vectorised training env drives all of its robots at once.

Rows of ``state``: see the ``S_*`` indices. ``params`` packs the configuration (``P_*``).
"""

from __future__ import annotations

import math

import numpy as np

from hal import compiled

#: Whether the compiled path can be used in this environment (numba is imported only by load()).
AVAILABLE = compiled.AVAILABLE

# state[r, :] of one robot
S_LEFT, S_RIGHT, S_SPINE, S_ACTIVITY, S_T_LAST, S_HAS_T, S_PHASE = range(7)
STATE_SIZE = 7

# params[:]
(
    P_FREQ,
    P_DUTY,
    P_LIFT,
    P_TURN_SWEEP,
    P_TRACK,
    P_STRIDE_RATE,
    P_SPINE_RATE,
    P_ACTIVITY_RATE,
    P_DAMPING,
    P_SINGULAR,
    P_POSTURE_GAIN,
    P_STEP_MAX,
    P_ITERATIONS,
) = range(13)
PARAM_SIZE = 13

CHAIN_BODY = 0


#: The functions load() compiles; until then they are plain Python.
_COMPILED = ("_toward", "_sym3_min_eig", "_leg_fk", "_dls_leg", "tick")
_loaded = False


def load() -> None:
    """Compile the kernel, or load its machine code from numba's on-disk cache (first call only).

    numba is imported here, not at module import: it costs ~0.4 s, which processes that use the
    pure-Python tick should not pay.
    """
    global _loaded
    if _loaded:
        return
    compiled.compile_functions(globals(), _COMPILED)
    _loaded = True


def entry(dispatcher, args: tuple):
    """The machine-code entry of compiled ``dispatcher`` for exactly the types of ``args``, or
    the dispatcher itself when no such version is compiled yet (or numba is not loaded).

    Calling the entry skips the dispatcher's per-call type resolution (about 90 ns per argument;
    the tick has 29). It is only valid for arguments of those same types, so a caller takes it
    once for arrays it owns and takes it again whenever it replaces one of them.
    """
    overloads = getattr(dispatcher, "overloads", None)
    if overloads is None:
        return dispatcher
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    found = overloads.get(sig)
    return dispatcher if found is None else found.entry_point


def _toward(current, target, max_delta):
    return current + min(max(target - current, -max_delta), max_delta)


def _sym3_min_eig(a, b, c, d, e, f):
    p1 = d * d + e * e + f * f
    q = (a + b + c) / 3.0
    if p1 < 1e-30:
        return min(a, b, c)
    p2 = (a - q) ** 2 + (b - q) ** 2 + (c - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    ba, bb, bc, bd, be, bf = (a - q) / p, (b - q) / p, (c - q) / p, d / p, e / p, f / p
    r = 0.5 * (ba * (bb * bc - bf * bf) - bd * (bd * bc - bf * be) + be * (bd * bf - bb * be))
    r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


def _leg_fk(k, q, kind, joint, vec, mat, axis, count, qpos0, site, feet, cols, anchors, axes):
    """Foot (girdle frame) and Jacobian columns of leg k at joint angles q (4, 4)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px, py, pz = 0.0, 0.0, 0.0
    for i in range(count[k]):
        vx, vy, vz = vec[k, i, 0], vec[k, i, 1], vec[k, i, 2]
        if kind[k, i] == CHAIN_BODY:
            m = mat[k, i]
            px, py, pz = (
                px + r00 * vx + r01 * vy + r02 * vz,
                py + r10 * vx + r11 * vy + r12 * vz,
                pz + r20 * vx + r21 * vy + r22 * vz,
            )
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
                r00 * m[0, 0] + r01 * m[1, 0] + r02 * m[2, 0],
                r00 * m[0, 1] + r01 * m[1, 1] + r02 * m[2, 1],
                r00 * m[0, 2] + r01 * m[1, 2] + r02 * m[2, 2],
                r10 * m[0, 0] + r11 * m[1, 0] + r12 * m[2, 0],
                r10 * m[0, 1] + r11 * m[1, 1] + r12 * m[2, 1],
                r10 * m[0, 2] + r11 * m[1, 2] + r12 * m[2, 2],
                r20 * m[0, 0] + r21 * m[1, 0] + r22 * m[2, 0],
                r20 * m[0, 1] + r21 * m[1, 1] + r22 * m[2, 1],
                r20 * m[0, 2] + r21 * m[1, 2] + r22 * m[2, 2],
            )
        else:
            j = joint[k, i]
            ax, ay, az = axis[k, i, 0], axis[k, i, 1], axis[k, i, 2]
            cx = px + r00 * vx + r01 * vy + r02 * vz
            cy = py + r10 * vx + r11 * vy + r12 * vz
            cz = pz + r20 * vx + r21 * vy + r22 * vz
            anchors[j, 0], anchors[j, 1], anchors[j, 2] = cx, cy, cz
            axes[j, 0] = r00 * ax + r01 * ay + r02 * az
            axes[j, 1] = r10 * ax + r11 * ay + r12 * az
            axes[j, 2] = r20 * ax + r21 * ay + r22 * az
            # Rodrigues rotation about the (unit) local axis, then the anchor stays fixed.
            ang = q[k, j] - qpos0[k, j]
            s, c = math.sin(ang), math.cos(ang)
            t = 1.0 - c
            m00, m01, m02 = c + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay
            m10, m11, m12 = t * ax * ay + s * az, c + t * ay * ay, t * ay * az - s * ax
            m20, m21, m22 = t * ax * az - s * ay, t * ay * az + s * ax, c + t * az * az
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
                r00 * m00 + r01 * m10 + r02 * m20,
                r00 * m01 + r01 * m11 + r02 * m21,
                r00 * m02 + r01 * m12 + r02 * m22,
                r10 * m00 + r11 * m10 + r12 * m20,
                r10 * m01 + r11 * m11 + r12 * m21,
                r10 * m02 + r11 * m12 + r12 * m22,
                r20 * m00 + r21 * m10 + r22 * m20,
                r20 * m01 + r21 * m11 + r22 * m21,
                r20 * m02 + r21 * m12 + r22 * m22,
            )
            px = cx - (r00 * vx + r01 * vy + r02 * vz)
            py = cy - (r10 * vx + r11 * vy + r12 * vz)
            pz = cz - (r20 * vx + r21 * vy + r22 * vz)
    sx, sy, sz = site[k, 0], site[k, 1], site[k, 2]
    fx = px + r00 * sx + r01 * sy + r02 * sz
    fy = py + r10 * sx + r11 * sy + r12 * sz
    fz = pz + r20 * sx + r21 * sy + r22 * sz
    feet[k, 0], feet[k, 1], feet[k, 2] = fx, fy, fz
    for j in range(4):
        ax, ay, az = axes[j, 0], axes[j, 1], axes[j, 2]
        rx, ry, rz = fx - anchors[j, 0], fy - anchors[j, 1], fz - anchors[j, 2]
        cols[j, 0] = ay * rz - az * ry
        cols[j, 1] = az * rx - ax * rz
        cols[j, 2] = ax * ry - ay * rx


def _dls_leg(cols, px, py, pz, perr, lam0, sigma_threshold, posture_gain, dq):
    """dls.dls_step on the columns (4, 3); writes the step into dq (4,), returns damped."""
    x0, y0, z0 = cols[0, 0], cols[0, 1], cols[0, 2]
    x1, y1, z1 = cols[1, 0], cols[1, 1], cols[1, 2]
    x2, y2, z2 = cols[2, 0], cols[2, 1], cols[2, 2]
    x3, y3, z3 = cols[3, 0], cols[3, 1], cols[3, 2]
    a = x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
    b = y0 * y0 + y1 * y1 + y2 * y2 + y3 * y3
    c = z0 * z0 + z1 * z1 + z2 * z2 + z3 * z3
    d = x0 * y0 + x1 * y1 + x2 * y2 + x3 * y3
    e = x0 * z0 + x1 * z1 + x2 * z2 + x3 * z3
    f = y0 * z0 + y1 * z1 + y2 * z2 + y3 * z3
    thr2 = sigma_threshold * sigma_threshold
    det_a = a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e)
    tr = a + b + c
    if tr > 0.0 and 4.0 * det_a > thr2 * tr * tr:
        damped = False
    else:
        damped = _sym3_min_eig(a, b, c, d, e, f) < thr2
    if damped:
        a += lam0
        b += lam0
        c += lam0
    i00, i01, i02 = b * c - f * f, e * f - d * c, d * f - e * b
    i11, i12, i22 = a * c - e * e, d * e - a * f, a * b - d * d
    det = a * i00 + d * i01 + e * i02
    if abs(det) < 1e-18:
        dq[0], dq[1], dq[2], dq[3] = 0.0, 0.0, 0.0, 0.0
        return damped
    wx = (i00 * px + i01 * py + i02 * pz) / det
    wy = (i01 * px + i11 * py + i12 * pz) / det
    wz = (i02 * px + i12 * py + i22 * pz) / det
    dq[0] = x0 * wx + y0 * wy + z0 * wz
    dq[1] = x1 * wx + y1 * wy + z1 * wz
    dq[2] = x2 * wx + y2 * wy + z2 * wz
    dq[3] = x3 * wx + y3 * wy + z3 * wz
    if posture_gain > 0.0:
        n0 = x1 * (y2 * z3 - z2 * y3) - x2 * (y1 * z3 - z1 * y3) + x3 * (y1 * z2 - z1 * y2)
        n1 = -(x0 * (y2 * z3 - z2 * y3) - x2 * (y0 * z3 - z0 * y3) + x3 * (y0 * z2 - z0 * y2))
        n2 = x0 * (y1 * z3 - z1 * y3) - x1 * (y0 * z3 - z0 * y3) + x3 * (y0 * z1 - z0 * y1)
        n3 = -(x0 * (y1 * z2 - z1 * y2) - x1 * (y0 * z2 - z0 * y2) + x2 * (y0 * z1 - z0 * y1))
        nn = n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3
        if nn > 1e-24:
            g = posture_gain * (n0 * perr[0] + n1 * perr[1] + n2 * perr[2] + n3 * perr[3]) / nn
            dq[0], dq[1], dq[2], dq[3] = (
                dq[0] + g * n0,
                dq[1] + g * n1,
                dq[2] + g * n2,
                dq[3] + g * n3,
            )
    return damped


def tick(
    t,
    cmd,
    state,
    q_legs,
    err,
    stance,
    out,
    params,
    phase_offsets,
    is_left,
    shift_coef,
    nominal,
    foot_x,
    lower,
    upper,
    posture,
    spine_amp,
    spine_phase,
    spine_weight,
    spine_idx,
    leg_idx,
    kind,
    joint,
    vec,
    mat,
    axis,
    count,
    qpos0,
    site,
):
    """One controller tick for each robot r: targets into ``out[r]`` (19,), state updated in place.

    ``t`` (n,) controller times, ``cmd`` (n, 3) clipped commands (left, right, spine).
    """
    two_pi = 2.0 * math.pi
    feet = np.empty((4, 3))
    cols = np.empty((4, 4, 3))
    anchors = np.empty((4, 3))
    axes = np.empty((4, 3))
    target = np.empty((4, 3))
    dq = np.empty(4)
    perr = np.empty(4)
    for r in range(t.shape[0]):
        st = state[r]
        tr = t[r]
        dt = 0.0 if st[S_HAS_T] == 0.0 else max(tr - st[S_T_LAST], 0.0)
        st[S_T_LAST], st[S_HAS_T] = tr, 1.0
        cl, cr, cs = cmd[r, 0], cmd[r, 1], cmd[r, 2]
        st[S_LEFT] = _toward(st[S_LEFT], cl, params[P_STRIDE_RATE] * dt)
        st[S_RIGHT] = _toward(st[S_RIGHT], cr, params[P_STRIDE_RATE] * dt)
        st[S_SPINE] = _toward(st[S_SPINE], cs, params[P_SPINE_RATE] * dt)
        al, ar, asp = st[S_LEFT], st[S_RIGHT], st[S_SPINE]
        moving = max(abs(al), abs(ar)) > 1e-6
        is_stop = cl == 0.0 and cr == 0.0 and cs == 0.0
        want = 1.0 if (not is_stop or moving) else 0.0
        act = _toward(st[S_ACTIVITY], want, params[P_ACTIVITY_RATE] * dt)
        st[S_ACTIVITY] = act
        phase = params[P_FREQ] * tr
        st[S_PHASE] = phase % 1.0
        lift = params[P_LIFT] * act
        phi = two_pi * phase
        b1, b2, b3, b4 = math.cos(phi), math.sin(phi), math.cos(2 * phi), math.sin(2 * phi)
        sx = 0.0 + 1.0 * shift_coef[0, 0]
        sx = sx + b1 * shift_coef[1, 0] + b2 * shift_coef[2, 0]
        sx = sx + b3 * shift_coef[3, 0] + b4 * shift_coef[4, 0]
        sy = 0.0 + 1.0 * shift_coef[0, 1]
        sy = sy + b1 * shift_coef[1, 1] + b2 * shift_coef[2, 1]
        sy = sy + b3 * shift_coef[3, 1] + b4 * shift_coef[4, 1]
        sx, sy = sx * act, sy * act
        turn = (ar - al) / params[P_TRACK] * params[P_TURN_SWEEP]
        duty = params[P_DUTY]
        swing_len = 1.0 - duty
        for k in range(4):
            lp = (phase - phase_offsets[k]) % 1.0
            if lp < swing_len:
                s = lp / swing_len
                cyc = s - math.sin(two_pi * s) / two_pi
                u, dz, on = 1.0 * (cyc - 0.5), lift * math.sin(math.pi * s), 0.0
            else:
                s = (lp - swing_len) / duty
                u, dz, on = 1.0 * (0.5 - s), 0.0, 1.0
            length = al if is_left[k] else ar
            target[k, 0] = nominal[k, 0] + u * length - sx
            target[k, 1] = nominal[k, 1] + u * turn * foot_x[k] - sy
            target[k, 2] = nominal[k, 2] + dz
            stance[r, k] = on
        q = q_legs[r]
        step_max = params[P_STEP_MAX]
        for _ in range(int(params[P_ITERATIONS])):
            for k in range(4):
                _leg_fk(
                    k,
                    q,
                    kind,
                    joint,
                    vec,
                    mat,
                    axis,
                    count,
                    qpos0,
                    site,
                    feet,
                    cols[k],
                    anchors,
                    axes,
                )
            for k in range(4):
                px = target[k, 0] - feet[k, 0]
                py = target[k, 1] - feet[k, 1]
                pz = target[k, 2] - feet[k, 2]
                for j in range(4):
                    perr[j] = posture[k, j] - q[k, j]
                _dls_leg(
                    cols[k],
                    px,
                    py,
                    pz,
                    perr,
                    params[P_DAMPING],
                    params[P_SINGULAR],
                    params[P_POSTURE_GAIN],
                    dq,
                )
                for j in range(4):
                    d = dq[j]
                    d = -step_max if d < -step_max else (step_max if d > step_max else d)
                    v = q[k, j] + d
                    lo, hi = lower[k, j], upper[k, j]
                    q[k, j] = lo if v < lo else (hi if v > hi else v)
                err[r, k] = math.sqrt(px * px + py * py + pz * pz)
        o = out[r]
        for i in range(spine_idx.shape[0]):
            o[spine_idx[i]] = act * spine_amp[i] * math.cos(phi + spine_phase[i]) + (
                spine_weight[i] * asp
            )
        for k in range(4):
            for j in range(4):
                o[leg_idx[k, j]] = q[k, j]
