"""Damped least squares for one 3x4 leg Jacobian, in plain floats.

numpy's per-call overhead dominates on 3x4 matrices (FACTS.md: a batched solve costs ~100 µs),
so this closed form works on Python floats: JJᵀ is a symmetric 3x3 whose eigenvalues, inverse and
J's null space (the 4 signed cofactors) all have short exact formulas.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]


def sym3_min_eig(a: float, b: float, c: float, d: float, e: float, f: float) -> float:
    """Smallest eigenvalue of the symmetric matrix [[a, d, e], [d, b, f], [e, f, c]]."""
    p1 = d * d + e * e + f * f
    q = (a + b + c) / 3.0
    if p1 < 1e-30:
        return min(a, b, c)
    p2 = (a - q) ** 2 + (b - q) ** 2 + (c - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    # B = (A - qI) / p; r = det(B) / 2 gives the angle of the trigonometric solution.
    ba, bb, bc, bd, be, bf = (a - q) / p, (b - q) / p, (c - q) / p, d / p, e / p, f / p
    r = 0.5 * (ba * (bb * bc - bf * bf) - bd * (bd * bc - bf * be) + be * (bd * bf - bb * be))
    r = -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


def dls_step(
    cols: list[Vec3],
    dp: Vec3,
    posture_err: list[float],
    lam0: float,
    sigma_threshold: float,
    posture_gain: float,
) -> tuple[list[float], bool]:
    """Joint step for one leg: Jᵀ(JJᵀ + λI)⁻¹Δp plus a posture term in J's null space.

    ``cols`` are J's four columns (d foot / d q_j); λ = λ0 only when σ_min(J) < threshold (eq. 9).
    Returns the step (4,) and whether damping was on.
    """
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = cols
    # A = J Jᵀ (symmetric 3x3)
    a = x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
    b = y0 * y0 + y1 * y1 + y2 * y2 + y3 * y3
    c = z0 * z0 + z1 * z1 + z2 * z2 + z3 * z3
    d = x0 * y0 + x1 * y1 + x2 * y2 + x3 * y3
    e = x0 * z0 + x1 * z1 + x2 * z2 + x3 * z3
    f = y0 * z0 + y1 * z1 + y2 * z2 + y3 * z3
    # Cheap lower bound first: λ_min = det / (λ1 λ2) >= det / (trace / 2)², so when that bound
    # clears the threshold the exact eigenvalue (eq. 9's σ_min²) is not needed.
    thr2 = sigma_threshold * sigma_threshold
    det_a = a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e)
    tr = a + b + c
    if tr > 0.0 and 4.0 * det_a > thr2 * tr * tr:
        damped = False
    else:
        damped = sym3_min_eig(a, b, c, d, e, f) < thr2
    if damped:
        a += lam0
        b += lam0
        c += lam0
    # Solve A w = dp by the adjugate (A symmetric).
    i00, i01, i02 = b * c - f * f, e * f - d * c, d * f - e * b
    i11, i12, i22 = a * c - e * e, d * e - a * f, a * b - d * d
    det = a * i00 + d * i01 + e * i02
    if abs(det) < 1e-18:
        return [0.0, 0.0, 0.0, 0.0], damped
    px, py, pz = dp
    wx = (i00 * px + i01 * py + i02 * pz) / det
    wy = (i01 * px + i11 * py + i12 * pz) / det
    wz = (i02 * px + i12 * py + i22 * pz) / det
    dq = [
        x0 * wx + y0 * wy + z0 * wz,
        x1 * wx + y1 * wy + z1 * wz,
        x2 * wx + y2 * wy + z2 * wz,
        x3 * wx + y3 * wy + z3 * wz,
    ]
    if posture_gain > 0.0:
        # Null space of a rank-3 J (3x4): the signed 3x3 minors with one column removed.
        n0 = x1 * (y2 * z3 - z2 * y3) - x2 * (y1 * z3 - z1 * y3) + x3 * (y1 * z2 - z1 * y2)
        n1 = -(x0 * (y2 * z3 - z2 * y3) - x2 * (y0 * z3 - z0 * y3) + x3 * (y0 * z2 - z0 * y2))
        n2 = x0 * (y1 * z3 - z1 * y3) - x1 * (y0 * z3 - z0 * y3) + x3 * (y0 * z1 - z0 * y1)
        n3 = -(x0 * (y1 * z2 - z1 * y2) - x1 * (y0 * z2 - z0 * y2) + x2 * (y0 * z1 - z0 * y1))
        nn = n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3
        if nn > 1e-24:
            g = (
                posture_gain
                * (
                    n0 * posture_err[0]
                    + n1 * posture_err[1]
                    + n2 * posture_err[2]
                    + n3 * posture_err[3]
                )
                / nn
            )
            dq = [dq[0] + g * n0, dq[1] + g * n1, dq[2] + g * n2, dq[3] + g * n3]
    return dq, damped
