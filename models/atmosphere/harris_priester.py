"""Modified Harris-Priester density (Montenbruck & Gill, Satellite Orbits, 3.5.2).

>>> import numpy as np
>>> from models.atmosphere import HarrisPriester
>>> r = np.array([6378137.0 + 500e3, 0.0, 0.0])
>>> rho = HarrisPriester().density(0.0, r, sun_gcrf=np.array([1.5e11, 0.0, 0.0]), r_gcrf=r)
>>> 1e-13 < rho < 3e-12
True
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.frames import geodetic_point

from .base import Atmosphere

__all__ = ["HarrisPriester", "harris_priester_density", "harris_priester_density_and_gradient", "KIND"]

KIND = 2          #: kind code of the compiled density


@kernel_jit
def harris_priester_density(par, tab, t, r_itrf, r_gcrf, sun):
    """``par = (n, lag)``; ``tab`` rows: height, minimum and maximum density, and the scale
    heights of both to the next row.  Zero outside the table's heights."""
    return _harris_priester(par, tab, r_itrf, r_gcrf, sun)[0]


@kernel_jit
def harris_priester_density_and_gradient(par, tab, t, M, r_itrf, r_gcrf, sun, grad):
    """The density, and its GCRF gradient into ``grad`` (``M``: GCRF -> ITRF): d rho/dh grad h +
    d rho/dc grad c, c = cos^2(psi/2), where grad h is the unit normal of the ellipsoid at the point's
    geodetic latitude and longitude (exact: h is the distance along that normal)."""
    rho, drho_dh, drho_dc, lat, lon, ux, uy, uz, ru, rn = _harris_priester(par, tab, r_itrf, r_gcrf, sun)
    cl = math.cos(lat)
    nx, ny, nz = cl * math.cos(lon), cl * math.sin(lon), math.sin(lat)        # ITRF normal = grad h
    u = (ux, uy, uz)
    for j in range(3):
        gh = M[0, j] * nx + M[1, j] * ny + M[2, j] * nz                        # its GCRF components
        gc = 0.5 * (u[j] - ru * r_gcrf[j] / rn) / rn
        grad[j] = drho_dh * gh + drho_dc * gc
    return rho


@kernel_jit
def _harris_priester(par, tab, r_itrf, r_gcrf, sun):
    """rho = d_min(h) + (d_max(h) - d_min(h)) c^(n/2), c = cos^2(psi/2), each d an exponential in the
    geodetic height h within a table row.  Returns rho, d rho/dh, d rho/dc, and the geometry the
    gradient needs (latitude, longitude, the bulge apex u, r.u/|r|, |r|)."""
    lat, lon, h = geodetic_point(r_itrf[0], r_itrf[1], r_itrf[2])
    # apex of the diurnal bulge: the Sun's direction turned by the lag in right ascension
    ra = math.atan2(sun[1], sun[0])
    dec = math.atan2(sun[2], math.sqrt(sun[0] ** 2 + sun[1] ** 2))
    ux = math.cos(dec) * math.cos(ra + par[1])
    uy = math.cos(dec) * math.sin(ra + par[1])
    uz = math.sin(dec)
    rn = math.sqrt(r_gcrf[0] ** 2 + r_gcrf[1] ** 2 + r_gcrf[2] ** 2)
    ru = (r_gcrf[0] * ux + r_gcrf[1] * uy + r_gcrf[2] * uz) / rn
    n = tab.shape[0]
    if h <= tab[0, 0] or h >= tab[n - 1, 0]:
        return 0.0, 0.0, 0.0, lat, lon, ux, uy, uz, ru, rn
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tab[mid, 0] <= h:
            lo = mid
        else:
            hi = mid
    i = lo
    dmin = tab[i, 1] * math.exp((tab[i, 0] - h) / tab[i, 3])
    dmax = tab[i, 2] * math.exp((tab[i, 0] - h) / tab[i, 4])
    cpsi2 = 0.5 + 0.5 * ru
    if cpsi2 < 0.0:
        cpsi2 = 0.0
    bulge = cpsi2 ** (par[0] / 2.0)
    drho_dh = -dmin / tab[i, 3] * (1.0 - bulge) - dmax / tab[i, 4] * bulge
    drho_dc = (dmax - dmin) * (par[0] / 2.0) * cpsi2 ** (par[0] / 2.0 - 1.0) if cpsi2 > 0.0 else 0.0
    return dmin + (dmax - dmin) * bulge, drho_dh, drho_dc, lat, lon, ux, uy, uz, ru, rn


class HarrisPriester(Atmosphere):
    """Modified Harris-Priester, mean solar activity table.

    Diurnal bulge apex lagging the Sun by 30 deg in right ascension; exponent
    ``n`` = 2 for low and 6 for polar orbits (default 6 for GRACE-like orbits).
    Heights above the WGS-84 ellipsoid; zero density outside 100-1000 km.
    """
    needs_sun = True
    _H = np.array([100, 120, 130, 140, 150, 160, 170, 180, 190, 200, 210, 220, 230, 240, 250, 260, 270, 280,
                   290, 300, 320, 340, 360, 380, 400, 420, 440, 460, 480, 500, 520, 540, 560, 580, 600, 620,
                   640, 660, 680, 700, 720, 740, 760, 780, 800, 840, 880, 920, 960, 1000], float) * 1e3
    _MIN = np.array([4.974e+05, 2.490e+04, 8.377e+03, 3.899e+03, 2.122e+03, 1.263e+03, 8.008e+02, 5.283e+02,
                     3.617e+02, 2.557e+02, 1.839e+02, 1.341e+02, 9.949e+01, 7.488e+01, 5.709e+01, 4.403e+01,
                     3.430e+01, 2.697e+01, 2.139e+01, 1.708e+01, 1.099e+01, 7.214e+00, 4.824e+00, 3.274e+00,
                     2.249e+00, 1.558e+00, 1.091e+00, 7.701e-01, 5.474e-01, 3.916e-01, 2.819e-01, 2.042e-01,
                     1.488e-01, 1.092e-01, 8.070e-02, 6.012e-02, 4.519e-02, 3.430e-02, 2.632e-02, 2.043e-02,
                     1.607e-02, 1.281e-02, 1.036e-02, 8.496e-03, 7.069e-03, 4.680e-03, 3.200e-03, 2.210e-03,
                     1.560e-03, 1.150e-03]) * 1e-12
    _MAX = np.array([4.974e+05, 2.490e+04, 8.710e+03, 4.059e+03, 2.215e+03, 1.344e+03, 8.758e+02, 6.010e+02,
                     4.297e+02, 3.162e+02, 2.396e+02, 1.853e+02, 1.455e+02, 1.157e+02, 9.308e+01, 7.555e+01,
                     6.182e+01, 5.095e+01, 4.226e+01, 3.526e+01, 2.511e+01, 1.819e+01, 1.337e+01, 9.955e+00,
                     7.492e+00, 5.684e+00, 4.355e+00, 3.362e+00, 2.612e+00, 2.042e+00, 1.605e+00, 1.267e+00,
                     1.005e+00, 7.997e-01, 6.390e-01, 5.123e-01, 4.121e-01, 3.325e-01, 2.691e-01, 2.185e-01,
                     1.779e-01, 1.452e-01, 1.190e-01, 9.776e-02, 8.059e-02, 5.741e-02, 4.210e-02, 3.130e-02,
                     2.360e-02, 1.810e-02]) * 1e-12

    def __init__(self, n: float = 6.0, lag_deg: float = 30.0):
        self.n = float(n)
        self.lag = math.radians(lag_deg)
        hmin = np.diff(self._H) / np.log(self._MIN[:-1] / self._MIN[1:])
        hmax = np.diff(self._H) / np.log(self._MAX[:-1] / self._MAX[1:])
        self._tab = np.ascontiguousarray(np.stack([self._H, self._MIN, self._MAX, np.append(hmin, hmin[-1]),
                                                   np.append(hmax, hmax[-1])], 1))
        self._par = np.array([self.n, self.lag])

    def kernel_form(self):
        return KIND, self._par, self._tab

    def density(self, t, r_itrf, sun_gcrf=None, r_gcrf=None):
        if sun_gcrf is None or r_gcrf is None:
            raise ValueError("Harris-Priester needs the Sun and the inertial position")
        return harris_priester_density(self._par, self._tab, float(t), np.asarray(r_itrf, float),
                                       np.asarray(r_gcrf, float), np.asarray(sun_gcrf, float))
