"""The compiled kernels of the spherical-harmonic field (see :mod:`models.gravity` for the formulation)
and their readable references: the column-wise recursion tables, the acceleration, its gradient and
the coefficient partials, one point or many; :func:`acceleration_reference` and
:func:`potential_reference` evaluate the equations plainly in numpy, for the tests.
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

__all__ = ["SCALE", "build_tables", "field_acceleration", "field_acceleration_and_gradient", "accel_point",
           "accel_many", "accel_grad_many", "coefficient_partials_at", "coefficient_codes", "derived_legendre",
           "acceleration_reference", "potential_reference"]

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


@_jit
def _accel_column(j, nlast, seed, uq, rho2, off, rec, ca):
    """Run the recursion down column j (rows j..nlast) from its sectorial seed and
    return the six acceleration sums (P1c, P1s, P3c, P3s, P4c, P4s) . R_nu."""
    base = off[j] - j
    i = base + j
    rm2 = 0.0
    rm1 = seed
    t1c = ca[i, 0] * rm1
    t1s = ca[i, 1] * rm1
    t3c = ca[i, 2] * rm1
    t3s = ca[i, 3] * rm1
    t4c = ca[i, 4] * rm1
    t4s = ca[i, 5] * rm1
    for nu in range(j + 1, nlast + 1):
        i = base + nu
        rv = rec[i, 0] * uq * rm1 - rec[i, 1] * rho2 * rm2
        t1c += ca[i, 0] * rv
        t1s += ca[i, 1] * rv
        t3c += ca[i, 2] * rv
        t3s += ca[i, 3] * rv
        t4c += ca[i, 4] * rv
        t4s += ca[i, 5] * rv
        rm2 = rm1
        rm1 = rv
    return t1c, t1s, t3c, t3s, t4c, t4s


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
    """Acceleration at one ITRF point (into out[0:3])."""
    r2, r, s, t, u, c, wc, ws, rho, uq, rho2, inv_rho = _point_geometry(x, y, z, R)
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    cj, sj = 1.0, 0.0          # cos/sin((j-1) lambda)
    seed = SCALE * rho * math.sqrt(3.0)   # R_11 (scaled, without mu/r)
    nlast = N + 1
    for j in range(1, M + 2):
        if j > 1:
            seed = seed * math.sqrt((2.0 * j + 1.0) / (2.0 * j)) * c * rho
            if seed == 0.0:
                break
        t1c, t1s, t3c, t3s, t4c, t4s = _accel_column(j, nlast, seed, uq, rho2, off, rec, ca)
        a1 += cj * t1c + sj * t1s
        a2 += cj * t1s - sj * t1c
        a3 += cj * t3c + sj * t3s
        a4 -= inv_rho * (cj * t4c + sj * t4s)
        cj, sj = cj * wc - sj * ws, sj * wc + cj * ws
    f = gm / (r2 * SCALE)
    out[0] = f * (a1 + a4 * s)
    out[1] = f * (a2 + a4 * t)
    out[2] = f * (a3 + a4 * u)


@_jit
def field_acceleration_and_gradient(x, y, z, gm, R, N, M, off, rec, ca, cg, out, hess):
    """Acceleration (out) and gradient (hess, 3x3) at one ITRF point."""
    r2, r, s, t, u, c, wc, ws, rho, uq, rho2, inv_rho = _point_geometry(x, y, z, R)
    a1 = a2 = a3 = a4 = 0.0
    a11 = a12 = a13 = a23 = a14 = a24 = a33 = a34 = a44 = 0.0
    # ---- column j = 1 (acceleration only), c^0
    t1c, t1s, t3c, t3s, t4c, t4s = _accel_column(1, N + 1, SCALE * rho * math.sqrt(3.0), uq, rho2, off, rec, ca)
    a1 += t1c
    a2 += t1s
    a3 += t3c
    a4 -= inv_rho * t4c
    # ---- columns j >= 2 with c^(j-2) scaling: gradient directly, acceleration times c
    cjm2, sjm2 = 1.0, 0.0                   # cos/sin((j-2) lambda)
    seed = SCALE * rho * math.sqrt(3.0)      # sectorial of column 1 (c^0) -> column 2: times sqrt(5/4) rho
    for j in range(2, M + 3):
        if j == 2:
            seed = seed * math.sqrt(5.0 / 4.0) * rho
        else:
            seed = seed * math.sqrt((2.0 * j + 1.0) / (2.0 * j)) * c * rho
            if seed == 0.0:
                break
        base = off[j] - j
        t1c = t1s = t3c = t3s = t4c = t4s = 0.0
        t5c = t5s = t6c = t6s = t7c = t7s = 0.0
        rm2 = 0.0
        rm1 = seed
        for nu in range(j, N + 3):
            i = base + nu
            if nu == j:
                rv = seed
            else:
                rv = rec[i, 0] * uq * rm1 - rec[i, 1] * rho2 * rm2
                rm2 = rm1
                rm1 = rv
            t1c += ca[i, 0] * rv
            t1s += ca[i, 1] * rv
            t3c += ca[i, 2] * rv
            t3s += ca[i, 3] * rv
            t4c += ca[i, 4] * rv
            t4s += ca[i, 5] * rv
            t5c += cg[i, 0] * rv
            t5s += cg[i, 1] * rv
            t6c += cg[i, 2] * rv
            t6s += cg[i, 3] * rv
            t7c += cg[i, 4] * rv
            t7s += cg[i, 5] * rv
        jm1 = j - 1.0
        # gradient terms, angle (j-2) lambda
        a11 += jm1 * (cjm2 * t1c + sjm2 * t1s)
        a12 += jm1 * (cjm2 * t1s - sjm2 * t1c)
        a13 += jm1 * (cjm2 * t3c + sjm2 * t3s)
        a23 += jm1 * (cjm2 * t3s - sjm2 * t3c)
        a14 -= jm1 * inv_rho * (cjm2 * t4c + sjm2 * t4s)
        a24 -= jm1 * inv_rho * (cjm2 * t4s - sjm2 * t4c)
        a33 += cjm2 * t5c + sjm2 * t5s
        a34 -= inv_rho * (cjm2 * t6c + sjm2 * t6s)
        a44 += inv_rho * inv_rho * (cjm2 * t7c + sjm2 * t7s)
        # acceleration terms, angle (j-1) lambda, times c
        cj1 = cjm2 * wc - sjm2 * ws
        sj1 = sjm2 * wc + cjm2 * ws
        a1 += c * (cj1 * t1c + sj1 * t1s)
        a2 += c * (cj1 * t1s - sj1 * t1c)
        a3 += c * (cj1 * t3c + sj1 * t3s)
        a4 -= c * inv_rho * (cj1 * t4c + sj1 * t4s)
        cjm2, sjm2 = cj1, sj1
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


# ============================================================================ reference implementation


@_jit
def coefficient_partials_at(x, y, z, gm, R, coef, out):
    """d acceleration / d coefficient at one ITRF point, into out (3, k).

    ``coef`` (k, 3) int rows (0 for C or 1 for S, n, m).  The acceleration is linear in the
    coefficients: each column is the module doc's a1..a4 sums with a single unit coefficient,
    from plain derived Legendre functions of the columns needed (fine to degree ~300).
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    s, t, u = x / r, y / r, z / r
    nmax = 0
    mmax = 0
    for k in range(coef.shape[0]):
        nmax = max(nmax, coef[k, 1])
        mmax = max(mmax, coef[k, 2])
    need = np.zeros(mmax + 2, np.bool_)
    for k in range(coef.shape[0]):
        need[coef[k, 2]] = True
        need[coef[k, 2] + 1] = True
    A = np.zeros((nmax + 2, mmax + 2))
    sect = 1.0
    for c in range(0, mmax + 2):
        if c == 1:
            sect = math.sqrt(3.0)
        elif c > 1:
            sect *= math.sqrt((2.0 * c + 1.0) / (2.0 * c))
        if not need[c] or c > nmax + 1:
            continue
        A[c, c] = sect
        for n in range(c + 1, nmax + 2):
            a = math.sqrt((2.0 * n + 1) * (2.0 * n - 1) / ((n - c) * (n + c)))
            v = a * u * A[n - 1, c]
            if n - c > 1:
                b = math.sqrt((2.0 * n + 1) * (n + c - 1) * (n - c - 1) / ((n - c) * (n + c) * (2.0 * n - 3)))
                v -= b * A[n - 2, c]
            A[n, c] = v
    rm = np.empty(mmax + 2)
    im = np.empty(mmax + 2)
    rm[0], im[0] = 1.0, 0.0
    for m in range(1, mmax + 2):
        rm[m] = rm[m - 1] * s - im[m - 1] * t
        im[m] = rm[m - 1] * t + im[m - 1] * s
    rr = R / r
    rho_n = np.empty(nmax + 1)
    rho_n[0] = gm / r2
    for n in range(1, nmax + 1):
        rho_n[n] = rho_n[n - 1] * rr
    for k in range(coef.shape[0]):
        isc = coef[k, 0] == 0
        n = coef[k, 1]
        m = coef[k, 2]
        cc = 1.0 if isc else 0.0
        ss = 1.0 - cc
        rho = rho_n[n]
        D = cc * rm[m] + ss * im[m]
        a1 = 0.0
        a2 = 0.0
        if m > 0:
            a1 = rho * m * A[n, m] * (cc * rm[m - 1] + ss * im[m - 1])
            a2 = rho * m * A[n, m] * (ss * rm[m - 1] - cc * im[m - 1])
        kk = 0.5 if m == 0 else 1.0
        q1 = math.sqrt(kk * (n - m) * (n + m + 1))
        q2 = math.sqrt(kk * (2.0 * n + 1) / (2.0 * n + 3) * (n + m + 1) * (n + m + 2))
        a3 = rho * q1 * A[n, m + 1] * D
        a4 = -rho * q2 * A[n + 1, m + 1] * D
        out[0, k] = a1 + a4 * s
        out[1, k] = a2 + a4 * t
        out[2, k] = a3 + a4 * u


def coefficient_codes(coefficients):
    """[('C'|'S', n, m), ...] as the (k, 3) int array of :func:`coefficient_partials_at`."""
    return np.array([(0 if k.upper() == "C" else 1, n, m) for k, n, m in coefficients], np.int64).reshape(-1, 3)


def derived_legendre(u, nmax):
    """Fully normalised derived Legendre functions Abar[n, m](u) = Pbar_nm(u) / cos^m(phi), n <= nmax."""
    A = np.zeros((nmax + 2, nmax + 2))
    A[0, 0] = 1.0
    for n in range(1, nmax + 1):
        A[n, n] = math.sqrt(3.0) if n == 1 else math.sqrt((2 * n + 1) / (2 * n)) * A[n - 1, n - 1]
        for m in range(0, n):
            a = math.sqrt((2 * n + 1) * (2 * n - 1) / ((n - m) * (n + m)))
            b = math.sqrt((2 * n + 1) * (n + m - 1) * (n - m - 1) / ((n - m) * (n + m) * (2 * n - 3))) if n - m > 1 else 0.0
            A[n, m] = a * u * A[n - 1, m] - (b * A[n - 2, m] if n >= 2 else 0.0)
    return A


def acceleration_reference(r_itrf, gm, radius, C, S, degree, order):
    """Readable Pines evaluation (module doc equations), numpy, one point.

    Uses plain normalised derived Legendre functions Abar_nm(u) and
    (s + j t)^m; fine to degree ~300 (overflows near the poles beyond that).
    """
    x, y, z = (float(v) for v in r_itrf)
    r = math.sqrt(x * x + y * y + z * z)
    s, t, u = x / r, y / r, z / r
    N, M = degree, order
    A = derived_legendre(u, N + 1)              # Abar[n, m] for n <= N+1, m <= N+2
    zc = (s + 1j * t) ** np.arange(N + 2)       # r_m + j i_m
    rm, im = zc.real, zc.imag
    a1 = a2 = a3 = a4 = 0.0
    for n in range(0, N + 1):
        rho_n = gm / r * (radius / r) ** n
        for m in range(0, min(n, M) + 1):
            c, s_ = C[n, m], S[n, m]
            k = 0.5 if m == 0 else 1.0
            D = c * rm[m] + s_ * im[m]
            if m > 0:
                E = c * rm[m - 1] + s_ * im[m - 1]
                F = s_ * rm[m - 1] - c * im[m - 1]
                a1 += rho_n * m * A[n, m] * E
                a2 += rho_n * m * A[n, m] * F
            q1 = math.sqrt(k * (n - m) * (n + m + 1))
            q2 = math.sqrt(k * (2 * n + 1) / (2 * n + 3) * (n + m + 1) * (n + m + 2))
            a3 += rho_n * q1 * A[n, m + 1] * D
            a4 -= rho_n * q2 * A[n + 1, m + 1] * D
    return np.array([a1 + a4 * s, a2 + a4 * t, a3 + a4 * u]) / r


def potential_reference(r_itrf, gm, radius, C, S, degree, order):
    """Gravitational potential U [m^2/s^2] (positive, central term included), Pines form (eq. 2.5)."""
    x, y, z = (float(v) for v in r_itrf)
    r = math.sqrt(x * x + y * y + z * z)
    s, t, u = x / r, y / r, z / r
    N = degree
    A = derived_legendre(u, N)
    zc = (s + 1j * t) ** np.arange(N + 1)
    U = 0.0
    for n in range(N + 1):
        for m in range(min(n, order) + 1):
            U += (radius / r) ** n * A[n, m] * (C[n, m] * zc[m].real + S[n, m] * zc[m].imag)
    return gm / r * U
