"""The Schwarzschild relativistic acceleration of a satellite in the Earth's field (IERS
Conventions 2010 eq. 10.12, PPN beta = gamma = 1; the Lense-Thirring and de Sitter terms, some
hundred times smaller at LAGEOS, are not included):

    a = GM / (c^2 r^3) [ (4 GM / r - v^2) r + 4 (r . v) v ]

>>> import numpy as np
>>> from models.forces import Relativity
>>> Relativity().name
'relativity'
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit


from models.constants import C_LIGHT, GM_EARTH_IERS

from .base import CompiledComponent

__all__ = ["Relativity", "relativity_term", "KIND"]

KIND = 7
#: the IERS 2010 (TT-compatible) GM of the Schwarzschild term
GM_EARTH = GM_EARTH_IERS


@kernel_jit
def relativity_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """Record ``par = (GM,)``."""
    gm = par[0]
    k = gm / (C_LIGHT * C_LIGHT)
    r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    rn = math.sqrt(r2)
    r3 = r2 * rn
    v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    rv = r[0] * v[0] + r[1] * v[1] + r[2] * v[2]
    A = (4.0 * gm / rn - v2) / r3
    B = 4.0 * rv / r3
    for i in range(3):
        a[i] += k * (A * r[i] + B * v[i])
    if want:
        dA_dr = -16.0 * gm / (r3 * r3) + 3.0 * v2 / (r3 * r2)      # d A / d r_j = dA_dr * r_j
        for i in range(3):
            for j in range(3):
                d_ij = 1.0 if i == j else 0.0
                dB_dr_j = 4.0 * v[j] / r3 - 12.0 * rv * r[j] / (r3 * r2)
                Ar[i, j] += k * (A * d_ij + r[i] * dA_dr * r[j] + v[i] * dB_dr_j)
                Av[i, j] += k * (r[i] * (-2.0 * v[j] / r3) + B * d_ij + v[i] * 4.0 * r[j] / r3)


class Relativity(CompiledComponent):
    """Schwarzschild term of the Earth (post-Newtonian, PPN beta = gamma = 1)."""
    kind = KIND
    term = staticmethod(relativity_term)
    name = "relativity"

    def __init__(self, gm: float = GM_EARTH):
        super().__init__()
        self.gm = float(gm)
        self._watch()

    @classmethod
    def examples(cls, spacecraft):
        return [cls()]

    def _build_record(self):
        return np.array([self.gm]), np.zeros((1, 1))

    def events(self) -> list:
        return []
