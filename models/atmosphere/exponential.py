"""Piecewise exponential density (Vallado, Fundamentals of Astrodynamics, Table 8-4), or one exponential.

>>> from models.atmosphere import ExponentialAtmosphere
>>> rho = ExponentialAtmosphere().density(0.0, [6378137.0 + 500e3, 0.0, 0.0])
>>> 5e-13 < rho < 1e-12
True
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.frames import geodetic_point

from .base import Atmosphere

__all__ = ["ExponentialAtmosphere", "exponential_density", "KIND_TABLE", "KIND_SINGLE"]

#: kind codes of the compiled density (see :mod:`models.atmosphere.compiled`)
KIND_TABLE = 1
KIND_SINGLE = 3


@kernel_jit
def exponential_density(par, tab, t, r_itrf, r_gcrf, sun):
    """Table model (``par[0] == 0``; ``tab`` rows: base height, base density, scale height)
    or one exponential (``par = (1, rho0, h0, H)``)."""
    h = geodetic_point(r_itrf[0], r_itrf[1], r_itrf[2])[2]
    if par[0] != 0.0:
        return par[1] * math.exp(-(h - par[2]) / par[3])
    i = 0
    n = tab.shape[0]
    while i < n - 1 and tab[i + 1, 0] <= h:
        i += 1
    return tab[i, 1] * math.exp(-(h - tab[i, 0]) / tab[i, 2])


class ExponentialAtmosphere(Atmosphere):
    """Piecewise exponential model (Vallado Table 8-4) by default; or one exponential
    ``rho0 * exp(-(h - h0) / scale_height)``.  Heights above the WGS-84 ellipsoid."""

    _H0 = np.array([0, 25, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120, 130, 140, 150, 180, 200, 250, 300,
                    350, 400, 450, 500, 600, 700, 800, 900, 1000], float) * 1e3
    _RHO0 = np.array([1.225, 3.899e-2, 1.774e-2, 3.972e-3, 1.057e-3, 3.206e-4, 8.770e-5, 1.905e-5, 3.396e-6,
                      5.297e-7, 9.661e-8, 2.438e-8, 8.484e-9, 3.845e-9, 2.070e-9, 5.464e-10, 2.789e-10,
                      7.248e-11, 2.418e-11, 9.518e-12, 3.725e-12, 1.585e-12, 6.967e-13, 1.454e-13,
                      3.614e-14, 1.170e-14, 5.245e-15, 3.019e-15])
    _HS = np.array([7.249, 6.349, 6.682, 7.554, 8.382, 7.714, 6.549, 5.799, 5.382, 5.877, 7.263, 9.473,
                    12.636, 16.149, 22.523, 29.740, 37.105, 45.546, 53.628, 53.298, 58.515, 60.828,
                    63.822, 71.835, 88.667, 124.64, 181.05, 268.00]) * 1e3

    def __init__(self, rho0: float | None = None, h0: float | None = None, scale_height: float | None = None):
        self.single = None if rho0 is None else (float(rho0), float(h0), float(scale_height))
        if self.single is None:
            self._par = np.zeros(4)
            self._tab = np.ascontiguousarray(np.stack([self._H0, self._RHO0, self._HS], 1))
        else:
            if not (self.single[0] >= 0 and self.single[2] > 0):
                raise ValueError("exponential atmosphere: rho0 must be >= 0 and the scale height > 0")
            self._par = np.array([1.0, *self.single])
            self._tab = np.zeros((1, 3))

    def kernel_form(self):
        return (KIND_SINGLE if self.single is not None else KIND_TABLE), self._par, self._tab

    def density(self, t, r_itrf, sun_gcrf=None, r_gcrf=None):
        r = np.asarray(r_itrf, float)
        return exponential_density(self._par, self._tab, float(t), r, r, np.zeros(3))
