"""The compiled kernels of the spherical-harmonic field (see :mod:`models.gravity` for the
formulation): the column-wise recursion tables, and the acceleration and its gradient at one point or
many.  The coefficient partials are in :mod:`models.gravity_partials`; the readable references, which
evaluate the same equations plainly in numpy for the tests, in :mod:`models.gravity_reference`.
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

__all__ = ["SCALE", "build_tables", "field_acceleration", "field_acceleration_and_gradient", "accel_point",
           "accel_many", "accel_grad_many"]

SCALE = 1e280


# ============================================================================ tables for the kernels


def build_tables(C, S, N, M):
    """Column-wise recursion coefficients and coefficient products.

    Columns j = 1..M+2, rows nu = j..N+2, flattened; ``off[j]`` is the index of (nu=j, j).
    rec[:,0:2] = a_nu_j, b_nu_j;  ca[:,0:6] = P1c P1s P3c P3s P4c P4s (acceleration);
    cg[:,0:6] = P5c P5s P6c P6s P7c P7s (gradient only).  With m the order of the
    coefficient and n its degree (k = 1/2 for m = 0, else 1):

    * P1 = j (C, S)_{nu, j}
    * P3 = q1 (C, S)_{nu, j-1},    q1 = sqrt(k (n-m)(n+m+1))
    * P4 = q2 (C, S)_{nu-1, j-1},  q2 = sqrt(k (2n+1)/(2n+3) (n+m+1)(n+m+2))
    * P5 = q5 (C, S)_{nu, j-2},    q5 = sqrt(k (n-m)(n-m-1)(n+m+1)(n+m+2))
    * P6 = q6 (C, S)_{nu-1, j-2},  q6 = sqrt(k (2n+1)/(2n+3) (n-m)(n+m+1)(n+m+2)(n+m+3))
    * P7 = q7 (C, S)_{nu-2, j-2},  q7 = sqrt(k (2n+1)/(2n+5) (n+m+1)(n+m+2)(n+m+3)(n+m+4))
    """
    J = M + 2
    off = np.zeros(J + 2, np.int64)
    for j in range(1, J + 1):
        off[j + 1] = off[j] + (N + 3 - j)
    size = int(off[J + 1])
    rec = np.zeros((size, 2))
    ca = np.zeros((size, 6))
    cg = np.zeros((size, 6))
    Cp = np.zeros((N + 3, M + 3))
    Sp = np.zeros((N + 3, M + 3))
    Cp[:N + 1, :M + 1] = C[:N + 1, :M + 1]
    Sp[:N + 1, :M + 1] = S[:N + 1, :M + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(1, J + 1):
            nu = np.arange(j, N + 3, dtype=float)
            sl = slice(off[j], off[j + 1])
            a = np.sqrt((2 * nu + 1) * (2 * nu - 1) / ((nu - j) * (nu + j)))
            b = np.sqrt((2 * nu + 1) * (nu + j - 1) * (nu - j - 1) / ((nu - j) * (nu + j) * (2 * nu - 3)))
            a[0] = 0.0
            b[:2] = 0.0
            rec[sl, 0], rec[sl, 1] = a, b
            iv = nu.astype(int)

            def coef(n_idx, m):
                ok = (n_idx >= m) & (n_idx >= 0) & (m <= M)
                nn = np.where(ok, n_idx, 0)
                return np.where(ok, Cp[nn, m], 0.0), np.where(ok, Sp[nn, m], 0.0)

            if j <= M:
                c, s = coef(iv, j)
                ca[sl, 0], ca[sl, 1] = j * c, j * s
            m = j - 1
            k = 0.5 if m == 0 else 1.0
            if m <= M:
                c, s = coef(iv, m)
                q1 = np.sqrt(k * (nu - m) * (nu + m + 1))
                ca[sl, 2], ca[sl, 3] = q1 * c, q1 * s
                n = nu - 1
                c, s = coef(iv - 1, m)
                q2 = np.sqrt(np.maximum(k * (2 * n + 1) / (2 * n + 3) * (n + m + 1) * (n + m + 2), 0.0))
                ca[sl, 4], ca[sl, 5] = q2 * c, q2 * s
            m = j - 2
            if j >= 2 and m <= M:
                k = 0.5 if m == 0 else 1.0
                c, s = coef(iv, m)
                q5 = np.sqrt(np.maximum(k * (nu - m) * (nu - m - 1) * (nu + m + 1) * (nu + m + 2), 0.0))
                cg[sl, 0], cg[sl, 1] = q5 * c, q5 * s
                n = nu - 1
                c, s = coef(iv - 1, m)
                q6 = np.sqrt(np.maximum(k * (2 * n + 1) / (2 * n + 3) * (n - m) * (n + m + 1) * (n + m + 2) * (n + m + 3), 0.0))
                cg[sl, 2], cg[sl, 3] = q6 * c, q6 * s
                n = nu - 2
                c, s = coef(iv - 2, m)
                q7 = np.sqrt(np.maximum(k * (2 * n + 1) / (2 * n + 5) * (n + m + 1) * (n + m + 2) * (n + m + 3) * (n + m + 4), 0.0))
                cg[sl, 4], cg[sl, 5] = q7 * c, q7 * s
    for arr in (rec, ca, cg):
        arr[~np.isfinite(arr)] = 0.0
    return off, rec, ca, cg


# ============================================================================ compiled kernels

_jit = kernel_jit


_NO_ACCEL_SUMS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@_jit
def _accel_row(tt, ca, i, rv):
    """The six acceleration sums (P1c, P1s, P3c, P3s, P4c, P4s) with row i's term at R_nu = rv added."""
    t1c, t1s, t3c, t3s, t4c, t4s = tt
    return (t1c + ca[i, 0] * rv, t1s + ca[i, 1] * rv, t3c + ca[i, 2] * rv, t3s + ca[i, 3] * rv,
            t4c + ca[i, 4] * rv, t4s + ca[i, 5] * rv)


@_jit
def _accel_column(j, nlast, seed, uq, rho2, off, rec, ca):
    """Run the recursion down column j (rows j..nlast) from its sectorial seed and
    return the six acceleration sums (P1c, P1s, P3c, P3s, P4c, P4s) . R_nu."""
    base = off[j] - j
    rm2 = 0.0
    rm1 = seed
    tt = _accel_row(_NO_ACCEL_SUMS, ca, base + j, rm1)
    for nu in range(j + 1, nlast + 1):
        i = base + nu
        rv = rec[i, 0] * uq * rm1 - rec[i, 1] * rho2 * rm2
        tt = _accel_row(tt, ca, i, rv)
        rm2 = rm1
        rm1 = rv
    return tt


@_jit
def _accel_two_columns(j, nlast, seed0, seed1, uq, rho2, off, rec, ca):
    """Columns j and j+1 together (rows j..nlast and j+1..nlast): the two sums of
    :func:`_accel_column`, each computed in the same order as there.  Each step down a column waits
    for the one before it (a chain of multiply-adds), so two independent chains in one loop keep the
    processor busy where one leaves it waiting: a third faster, and the same numbers to the bit."""
    b0 = off[j] - j
    b1 = off[j + 1] - (j + 1)
    tt = _accel_row(_NO_ACCEL_SUMS, ca, b0 + j, seed0)                   # column j, rows j and j+1
    p2 = seed0
    p1 = rec[b0 + j + 1, 0] * uq * seed0 - rec[b0 + j + 1, 1] * rho2 * 0.0
    tt = _accel_row(tt, ca, b0 + j + 1, p1)
    uu = _accel_row(_NO_ACCEL_SUMS, ca, b1 + j + 1, seed1)                 # column j+1, row j+1
    q2 = 0.0
    q1 = seed1
    for nu in range(j + 2, nlast + 1):
        i = b0 + nu
        k = b1 + nu
        rv = rec[i, 0] * uq * p1 - rec[i, 1] * rho2 * p2
        sv = rec[k, 0] * uq * q1 - rec[k, 1] * rho2 * q2
        tt = _accel_row(tt, ca, i, rv)
        uu = _accel_row(uu, ca, k, sv)
        p2 = p1
        p1 = rv
        q2 = q1
        q1 = sv
    return tt, uu


@_jit
def _accel_combine(acc, tt, cj, sj, wc, ws, inv_rho):
    """Add one column's sums at the angle (j-1) lambda = (cj, sj) to the four acceleration sums;
    returns them and the next angle."""
    a1, a2, a3, a4 = acc
    t1c, t1s, t3c, t3s, t4c, t4s = tt
    a1 += cj * t1c + sj * t1s
    a2 += cj * t1s - sj * t1c
    a3 += cj * t3c + sj * t3s
    a4 -= inv_rho * (cj * t4c + sj * t4s)
    return (a1, a2, a3, a4), cj * wc - sj * ws, sj * wc + cj * ws


@_jit
def _point_geometry(x, y, z, R):
    """Direction cosines s, t, u; c = cos(latitude); (wc, ws) = (cos, sin) of the longitude
    (1, 0 at the poles, where the longitude only multiplies zeros); rho = R/r and its uses."""
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    s, t, u = x / r, y / r, z / r
    c = math.sqrt(s * s + t * t)
    if c > 0.0:
        wc, ws = s / c, t / c
    else:
        wc, ws = 1.0, 0.0
    rho = R / r
    return r2, r, s, t, u, c, wc, ws, rho, u * rho, rho * rho, r / R


@_jit
def field_acceleration(x, y, z, gm, R, N, M, off, rec, ca, out):
    """Acceleration at one ITRF point (into out[0:3]): the columns two at a time."""
    r2, r, s, t, u, c, wc, ws, rho, uq, rho2, inv_rho = _point_geometry(x, y, z, R)
    acc = (0.0, 0.0, 0.0, 0.0)
    cj, sj = 1.0, 0.0          # cos/sin((j-1) lambda)
    seed = SCALE * rho * math.sqrt(3.0)   # R_11 (scaled, without mu/r)
    nlast = N + 1
    J = M + 1
    j = 1
    while j <= J:
        if j > 1:
            seed = seed * math.sqrt((2.0 * j + 1.0) / (2.0 * j)) * c * rho
            if seed == 0.0:
                break
        seed1 = seed * math.sqrt((2.0 * j + 3.0) / (2.0 * j + 2.0)) * c * rho
        if j + 1 <= J and j + 2 <= nlast and seed1 != 0.0:
            ta, tb = _accel_two_columns(j, nlast, seed, seed1, uq, rho2, off, rec, ca)
            acc, cj, sj = _accel_combine(acc, ta, cj, sj, wc, ws, inv_rho)
            acc, cj, sj = _accel_combine(acc, tb, cj, sj, wc, ws, inv_rho)
            seed = seed1
            j += 2
        else:
            tt = _accel_column(j, nlast, seed, uq, rho2, off, rec, ca)
            acc, cj, sj = _accel_combine(acc, tt, cj, sj, wc, ws, inv_rho)
            j += 1
    a1, a2, a3, a4 = acc
    f = gm / (r2 * SCALE)
    out[0] = f * (a1 + a4 * s)
    out[1] = f * (a2 + a4 * t)
    out[2] = f * (a3 + a4 * u)


@_jit
def _grad_row(tt, ca, cg, i, rv):
    """The twelve sums of :func:`_grad_column` with row i's term at R_nu = rv added."""
    t1c, t1s, t3c, t3s, t4c, t4s, t5c, t5s, t6c, t6s, t7c, t7s = tt
    return (t1c + ca[i, 0] * rv, t1s + ca[i, 1] * rv, t3c + ca[i, 2] * rv, t3s + ca[i, 3] * rv,
            t4c + ca[i, 4] * rv, t4s + ca[i, 5] * rv, t5c + cg[i, 0] * rv, t5s + cg[i, 1] * rv,
            t6c + cg[i, 2] * rv, t6s + cg[i, 3] * rv, t7c + cg[i, 4] * rv, t7s + cg[i, 5] * rv)


_NO_GRAD_SUMS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@_jit
def _grad_column(j, nlast, seed, uq, rho2, off, rec, ca, cg):
    """Column j (rows j..nlast) from its sectorial seed: the twelve sums of the acceleration
    (P1, P3, P4) and the gradient (P5, P6, P7), cosine and sine, times R_nu."""
    base = off[j] - j
    tt = _grad_row(_NO_GRAD_SUMS, ca, cg, base + j, seed)
    rm2 = 0.0
    rm1 = seed
    for nu in range(j + 1, nlast + 1):
        i = base + nu
        rv = rec[i, 0] * uq * rm1 - rec[i, 1] * rho2 * rm2
        rm2 = rm1
        rm1 = rv
        tt = _grad_row(tt, ca, cg, i, rv)
    return tt


@_jit
def _grad_two_columns(j, nlast, seed0, seed1, uq, rho2, off, rec, ca, cg):
    """Columns j and j+1 together: the sums of :func:`_grad_column` for each, computed in the same
    order as there, with the two recursions interleaved (see :func:`_accel_two_columns`)."""
    b0 = off[j] - j
    b1 = off[j + 1] - (j + 1)
    tt = _grad_column(j, j + 1, seed0, uq, rho2, off, rec, ca, cg)         # column j, rows j and j+1
    p2 = seed0
    p1 = rec[b0 + j + 1, 0] * uq * seed0 - rec[b0 + j + 1, 1] * rho2 * 0.0
    uu = _grad_row(_NO_GRAD_SUMS, ca, cg, b1 + j + 1, seed1)               # column j+1, row j+1
    q2 = 0.0
    q1 = seed1
    for nu in range(j + 2, nlast + 1):
        i = b0 + nu
        k = b1 + nu
        rv = rec[i, 0] * uq * p1 - rec[i, 1] * rho2 * p2
        sv = rec[k, 0] * uq * q1 - rec[k, 1] * rho2 * q2
        p2 = p1
        p1 = rv
        q2 = q1
        q1 = sv
        tt = _grad_row(tt, ca, cg, i, rv)
        uu = _grad_row(uu, ca, cg, k, sv)
    return tt, uu


@_jit
def _grad_combine(acc, tt, j, cjm2, sjm2, wc, ws, c, inv_rho):
    """Add column j's sums (j >= 2, scaled by c^(j-2)) to the thirteen sums: the gradient terms at
    the angle (j-2) lambda = (cjm2, sjm2), the acceleration terms at (j-1) lambda times c; returns
    them and the angle (j-1) lambda."""
    a1, a2, a3, a4, a11, a12, a13, a23, a14, a24, a33, a34, a44 = acc
    t1c, t1s, t3c, t3s, t4c, t4s, t5c, t5s, t6c, t6s, t7c, t7s = tt
    jm1 = j - 1.0
    a11 += jm1 * (cjm2 * t1c + sjm2 * t1s)
    a12 += jm1 * (cjm2 * t1s - sjm2 * t1c)
    a13 += jm1 * (cjm2 * t3c + sjm2 * t3s)
    a23 += jm1 * (cjm2 * t3s - sjm2 * t3c)
    a14 -= jm1 * inv_rho * (cjm2 * t4c + sjm2 * t4s)
    a24 -= jm1 * inv_rho * (cjm2 * t4s - sjm2 * t4c)
    a33 += cjm2 * t5c + sjm2 * t5s
    a34 -= inv_rho * (cjm2 * t6c + sjm2 * t6s)
    a44 += inv_rho * inv_rho * (cjm2 * t7c + sjm2 * t7s)
    cj1 = cjm2 * wc - sjm2 * ws
    sj1 = sjm2 * wc + cjm2 * ws
    a1 += c * (cj1 * t1c + sj1 * t1s)
    a2 += c * (cj1 * t1s - sj1 * t1c)
    a3 += c * (cj1 * t3c + sj1 * t3s)
    a4 -= c * inv_rho * (cj1 * t4c + sj1 * t4s)
    return (a1, a2, a3, a4, a11, a12, a13, a23, a14, a24, a33, a34, a44), cj1, sj1


@_jit
def field_acceleration_and_gradient(x, y, z, gm, R, N, M, off, rec, ca, cg, out, hess):
    """Acceleration (out) and gradient (hess, 3x3) at one ITRF point: column 1 for the acceleration
    alone, then the columns j >= 2 (with c^(j-2) scaling: the gradient directly, the acceleration
    times c) two at a time."""
    r2, r, s, t, u, c, wc, ws, rho, uq, rho2, inv_rho = _point_geometry(x, y, z, R)
    t1c, t1s, t3c, t3s, t4c, t4s = _accel_column(1, N + 1, SCALE * rho * math.sqrt(3.0), uq, rho2, off, rec, ca)
    acc = (0.0 + t1c, 0.0 + t1s, 0.0 + t3c, 0.0 - inv_rho * t4c, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    cjm2, sjm2 = 1.0, 0.0                   # cos/sin((j-2) lambda)
    seed = SCALE * rho * math.sqrt(3.0) * math.sqrt(5.0 / 4.0) * rho    # column 2's sectorial (c^0)
    nlast = N + 2
    J = M + 2
    j = 2
    while j <= J:
        if j > 2:
            seed = seed * math.sqrt((2.0 * j + 1.0) / (2.0 * j)) * c * rho
            if seed == 0.0:
                break
        seed1 = seed * math.sqrt((2.0 * j + 3.0) / (2.0 * j + 2.0)) * c * rho
        if j + 1 <= J and j + 2 <= nlast and seed1 != 0.0:
            ta, tb = _grad_two_columns(j, nlast, seed, seed1, uq, rho2, off, rec, ca, cg)
            acc, cjm2, sjm2 = _grad_combine(acc, ta, j, cjm2, sjm2, wc, ws, c, inv_rho)
            acc, cjm2, sjm2 = _grad_combine(acc, tb, j + 1, cjm2, sjm2, wc, ws, c, inv_rho)
            seed = seed1
            j += 2
        else:
            ta = _grad_column(j, nlast, seed, uq, rho2, off, rec, ca, cg)
            acc, cjm2, sjm2 = _grad_combine(acc, ta, j, cjm2, sjm2, wc, ws, c, inv_rho)
            j += 1
    a1, a2, a3, a4, a11, a12, a13, a23, a14, a24, a33, a34, a44 = acc
    f = gm / (r2 * SCALE)
    out[0] = f * (a1 + a4 * s)
    out[1] = f * (a2 + a4 * t)
    out[2] = f * (a3 + a4 * u)
    g = gm / (r2 * r * SCALE)
    b0, b1, b2 = a14 * g, a24 * g, a34 * g
    d = a4 * g
    e0, e1, e2 = s, t, u
    h44 = a44 * g
    hess[0, 0] = a11 * g + 2 * b0 * e0 + h44 * e0 * e0 + d
    hess[1, 1] = -a11 * g + 2 * b1 * e1 + h44 * e1 * e1 + d
    hess[2, 2] = a33 * g + 2 * b2 * e2 + h44 * e2 * e2 + d
    hess[0, 1] = hess[1, 0] = a12 * g + b0 * e1 + e0 * b1 + h44 * e0 * e1
    hess[0, 2] = hess[2, 0] = a13 * g + b0 * e2 + e0 * b2 + h44 * e0 * e2
    hess[1, 2] = hess[2, 1] = a23 * g + b1 * e2 + e1 * b2 + h44 * e1 * e2


@_jit
def accel_point(r, gm, R, N, M, off, rec, ca, out):
    """One point, with the checks of ``_check_positions`` (False: not finite or deep inside the Earth)."""
    x, y, z = r[0], r[1], r[2]
    rr = math.sqrt(x * x + y * y + z * z)
    if not (math.isfinite(rr) and rr >= 0.5 * R):
        return False
    field_acceleration(x, y, z, gm, R, N, M, off, rec, ca, out)
    return True


@_jit
def accel_many(pos, gm, R, N, M, off, rec, ca, out):
    for k in range(pos.shape[0]):
        field_acceleration(pos[k, 0], pos[k, 1], pos[k, 2], gm, R, N, M, off, rec, ca, out[k])


@_jit
def accel_grad_many(pos, gm, R, N, M, off, rec, ca, cg, out, hess):
    for k in range(pos.shape[0]):
        field_acceleration_and_gradient(pos[k, 0], pos[k, 1], pos[k, 2], gm, R, N, M, off, rec, ca, cg, out[k], hess[k])
