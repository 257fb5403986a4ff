"""Solid Earth tides on the orbit: the degree-2 geopotential raised by the Sun and the Moon
(IERS Conventions 2010 §6.2.1, step 1: the frequency-independent Love numbers k20, k21, k22 of
the anelastic Earth; step 2 and the degree-3 and degree-4 terms, below 1 % of it, are not included).

Eq. 6.6 summed over the orders in closed form: for a body of mass GM_j at the Earth-fixed unit
vector e and distance d, and the satellite at Earth-fixed r,

    dU = (GM_j R^5 / d^3) sum_m k2m H_m(r) / |r|^5,
    H_0 = (3 z^2 - r^2) / 2 * (3 e_z^2 - 1) / 2,
    H_1 = 3 z e_z (x e_x + y e_y),
    H_2 = 3/4 [(x^2 - y^2)(e_x^2 - e_y^2) + 4 x y e_x e_y],

(with k2m = k2 the sum is k2 R^5 / (d^3 r^3) P2(cos psi), the classic form).  The acceleration is
the gradient, turned back to the inertial frame; its gradient (A_r, some 1e-15 / s^2) by central
differences of the same function.  The tide system: the tide above includes its permanent part,
right for a tide-free field; with a zero-tide field (GGM05S) the permanent part is already in the
field's C20, and ``zero_tide=True`` removes it again (IERS 2010 eq. 6.13: dC20_perm = A0 H0 k20 =
4.4228e-8 x -0.31460 x k20, normalised).

>>> from models.forces import SolidTides
>>> SolidTides().name
'solid_tides'
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit
from models.constants import GM_EARTH_IERS, GM_MOON, GM_SUN

from .base import CompiledComponent

__all__ = ["SolidTides", "solid_tides_term", "KIND", "K2"]

KIND = 8
K2 = (0.29525, 0.29470, 0.29801)          #: k20, k21, k22 (IERS 2010 Table 6.3, anelastic, real parts)
PERMANENT_C20_PER_K20 = 4.4228e-8 * -0.31460   #: A0 H0 (IERS 2010 eq. 6.13): dC20_perm = this x k20


@kernel_jit
def _tide_itrf(x, y, z, par, bodies, out):
    """Tidal acceleration at the Earth-fixed point (x, y, z) from the Earth-fixed bodies (2, 3)."""
    k20, k21, k22, R = par[0], par[1], par[2], par[3]
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    r5 = r2 * r2 * r
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if par[6] != 0.0:
        # a normalised C20 of par[6]: U = GM R^2 sqrt(5) C20 (3 z^2 - r^2) / (2 r^5)
        F = 0.5 * (3.0 * z * z - r2)
        g = par[7] * R * R * math.sqrt(5.0) * par[6]
        out[0] += g * (-x / r5 - 5.0 * F * x / (r5 * r2))
        out[1] += g * (-y / r5 - 5.0 * F * y / (r5 * r2))
        out[2] += g * (2.0 * z / r5 - 5.0 * F * z / (r5 * r2))
    for j in range(2):
        bx, by, bz = bodies[j, 0], bodies[j, 1], bodies[j, 2]
        d = math.sqrt(bx * bx + by * by + bz * bz)
        ex, ey, ez = bx / d, by / d, bz / d
        c = par[4 + j] * R ** 5 / (d * d * d)
        p0 = 0.5 * (3.0 * ez * ez - 1.0)
        H0 = 0.5 * (3.0 * z * z - r2) * p0
        g0 = (-x * p0, -y * p0, 2.0 * z * p0)
        s = x * ex + y * ey
        H1 = 3.0 * z * ez * s
        g1 = (3.0 * z * ez * ex, 3.0 * z * ez * ey, 3.0 * ez * s)
        q = ex * ex - ey * ey
        H2 = 0.75 * ((x * x - y * y) * q + 4.0 * x * y * ex * ey)
        g2 = (0.75 * (2.0 * x * q + 4.0 * y * ex * ey), 0.75 * (-2.0 * y * q + 4.0 * x * ex * ey), 0.0)
        H = k20 * H0 + k21 * H1 + k22 * H2
        f = 5.0 * H / (r5 * r2)
        out[0] += c * ((k20 * g0[0] + k21 * g1[0] + k22 * g2[0]) / r5 - f * x)
        out[1] += c * ((k20 * g0[1] + k21 * g1[1] + k22 * g2[1]) / r5 - f * y)
        out[2] += c * ((k20 * g0[2] + k21 * g1[2] + k22 * g2[2]) / r5 - f * z)


@kernel_jit
def solid_tides_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """Record ``par = (k20, k21, k22, R, GM_sun, GM_moon, C20 correction, GM_earth)``; ``M`` turns GCRF
    into ITRF."""
    bodies = np.empty((2, 3))
    for i in range(3):
        bodies[0, i] = M[i, 0] * sun[0] + M[i, 1] * sun[1] + M[i, 2] * sun[2]
        bodies[1, i] = M[i, 0] * moon[0] + M[i, 1] * moon[1] + M[i, 2] * moon[2]
    ri = np.empty(3)
    for i in range(3):
        ri[i] = M[i, 0] * r[0] + M[i, 1] * r[1] + M[i, 2] * r[2]
    ai = np.empty(3)
    _tide_itrf(ri[0], ri[1], ri[2], par, bodies, ai)
    for i in range(3):
        a[i] += M[0, i] * ai[0] + M[1, i] * ai[1] + M[2, i] * ai[2]
    if want:
        h = 1.0
        ap = np.empty(3)
        am = np.empty(3)
        G = np.empty((3, 3))                  # Earth-fixed gradient
        for j in range(3):
            p = ri.copy()
            p[j] += h
            _tide_itrf(p[0], p[1], p[2], par, bodies, ap)
            p[j] -= 2.0 * h
            _tide_itrf(p[0], p[1], p[2], par, bodies, am)
            for i in range(3):
                G[i, j] = (ap[i] - am[i]) / (2.0 * h)
        for i in range(3):                     # M^T G M
            for j in range(3):
                s = 0.0
                for k in range(3):
                    for q in range(3):
                        s += M[k, i] * G[k, q] * M[q, j]
                Ar[i, j] += s


class SolidTides(CompiledComponent):
    """The solid Earth tides of the Sun and Moon on the geopotential (IERS 2010 step 1)."""
    kind = KIND
    term = staticmethod(solid_tides_term)
    name = "solid_tides"
    uses_sun = uses_moon = True
    needs_ephemeris = True

    def __init__(self, k2=K2, radius: float = 6378136.6, gm_sun: float = GM_SUN, gm_moon: float = GM_MOON,
                 gm_earth: float = GM_EARTH_IERS, zero_tide: bool = False):
        super().__init__()
        self.k2 = tuple(float(k) for k in k2)
        if len(self.k2) != 3:
            raise ValueError(f"solid tides need (k20, k21, k22), got {k2!r}")
        self.radius = float(radius)
        self.gm = (float(gm_sun), float(gm_moon))
        self.gm_earth = float(gm_earth)
        self.zero_tide = bool(zero_tide)
        #: the permanent part removed for a zero-tide field (normalised C20)
        self.c20_correction = -PERMANENT_C20_PER_K20 * self.k2[0] if self.zero_tide else 0.0
        self._watch()

    @classmethod
    def examples(cls, spacecraft):
        return [cls(), cls((0.3, 0.3, 0.3), zero_tide=True)]

    def _build_record(self):
        return np.array([*self.k2, self.radius, *self.gm, self.c20_correction, self.gm_earth]), np.zeros((1, 1))

    def events(self) -> list:
        return []
