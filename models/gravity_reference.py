"""The readable references of the spherical-harmonic field's compiled kernels
(:mod:`models.gravity_kernels`): the acceleration and the potential evaluated plainly in numpy, one
point, term by term from the fully normalised derived Legendre functions (Pines' formulation; see
:mod:`models.gravity`).  The tests hold the kernels to them.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["derived_legendre", "acceleration_reference", "potential_reference"]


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
