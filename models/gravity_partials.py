"""The partial derivatives of the spherical-harmonic acceleration with respect to chosen Stokes
coefficients, compiled, for the estimation of gravity coefficients (the variational equations of
:mod:`models.propagation`); see :mod:`models.gravity` for the formulation.
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

__all__ = ["coefficient_partials_at", "coefficient_codes"]

_jit = kernel_jit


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
