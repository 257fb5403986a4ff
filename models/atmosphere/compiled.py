"""The compiled densities by kind code, for the force kernel.

``density(kind, par, tab, t, r_itrf, r_gcrf, sun)`` calls the same compiled
function that the model's own ``density`` method calls; ``kind`` and the arrays
come from ``model.kernel_form()``.  A new compiled density model adds its kind
code and one branch here.
"""
from __future__ import annotations


import numpy as np

from models.compiled import kernel_jit

from . import exponential, harris_priester, msis

__all__ = ["density", "density_and_gradient", "NONE"]

NONE = 0          #: no compiled density (the drag stays in Python)


@kernel_jit
def density(kind, par, tab, t, r_itrf, r_gcrf, sun):
    if kind == exponential.KIND_TABLE or kind == exponential.KIND_SINGLE:
        return exponential.exponential_density(par, tab, t, r_itrf, r_gcrf, sun)
    if kind == harris_priester.KIND:
        return harris_priester.harris_priester_density(par, tab, t, r_itrf, r_gcrf, sun)
    if kind == msis.KIND:
        return msis.gridded_density(par, tab, t, r_itrf, r_gcrf, sun)
    return 0.0


@kernel_jit
def density_and_gradient(kind, par, tab, t, M, r_gcrf, sun, step, grad):
    """Density at the GCRF position ``r_gcrf`` (``M``: GCRF -> ITRF) and, into ``grad``, its GCRF
    gradient (``step`` = 0: no gradient): the model's own where it has one (Harris-Priester, gridded
    MSIS), else central differences of ``step`` metres.  The rotation is linear: a GCRF step of
    ``step`` along axis j moves the ITRF position by ``step`` M[:, j]."""
    ri = np.empty(3)
    for a in range(3):
        ri[a] = M[a, 0] * r_gcrf[0] + M[a, 1] * r_gcrf[1] + M[a, 2] * r_gcrf[2]
    if kind == harris_priester.KIND and step > 0.0:
        return harris_priester.harris_priester_density_and_gradient(par, tab, t, M, ri, r_gcrf, sun, grad)
    if kind == msis.KIND and step > 0.0:
        return msis.gridded_density_and_gradient(par, tab, t, M, ri, sun, grad)
    rho = density(kind, par, tab, t, ri, r_gcrf, sun)
    if step > 0.0:
        rp = r_gcrf.copy()
        rip = np.empty(3)
        for j in range(3):
            rp[j] = r_gcrf[j] + step
            for a in range(3):
                rip[a] = ri[a] + step * M[a, j]
            up = density(kind, par, tab, t, rip, rp, sun)
            rp[j] = r_gcrf[j] - step
            for a in range(3):
                rip[a] = ri[a] - step * M[a, j]
            dn = density(kind, par, tab, t, rip, rp, sun)
            rp[j] = r_gcrf[j]
            grad[j] = (up - dn) / (2.0 * step)
    return rho
