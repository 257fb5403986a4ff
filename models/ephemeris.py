"""Sun and Moon positions in GCRF [m].

* :class:`AnalyticalEphemeris` -- the low-precision series of Montenbruck & Gill
  (Sun ~0.1 deg, Moon ~few arcmin); no data, the light default.
* :class:`DE421Ephemeris` -- JPL DE421 through jplephem and the ``de421``
  package (Chebyshev series in a wheel; geocentric, km -> m).

Both are bound to a reference epoch and take seconds past it.  Wrap either in
:class:`CachedEphemeris` to sample it on a grid once and interpolate with cubic
Hermite polynomials (sub-millimetre for the Moon at 600 s nodes) -- the force
model does this so that each force evaluation costs microseconds.
"""
from __future__ import annotations

import functools

import numpy as np

from .constants import AU
from .time import Epoch

_EPS_J2000 = np.radians(23.43929111)


class Ephemeris:
    def __init__(self, epoch: Epoch):
        self.epoch = Epoch(epoch)

    def sun(self, t) -> np.ndarray:
        return self.sun_pv(t)[0]

    def moon(self, t) -> np.ndarray:
        return self.moon_pv(t)[0]

    def sun_pv(self, t):
        raise NotImplementedError

    def moon_pv(self, t):
        raise NotImplementedError

    def _pv_by_difference(self, f, t, h=30.0):
        return f(t), (f(t + h) - f(t - h)) / (2 * h)


class AnalyticalEphemeris(Ephemeris):
    """Montenbruck & Gill (2000) sec. 3.3.2 low-precision Sun and Moon, ecliptic -> EME2000."""

    def _T(self, t):
        jd1, jd2 = (self.epoch + float(t)).jd("TT")
        return ((jd1 - 2451545.0) + jd2) / 36525.0

    def _sun(self, t):
        T = self._T(t)
        M = np.radians(357.5256 + 35999.049 * T)
        lon = np.radians(282.9400) + M + np.radians((6892.0 * np.sin(M) + 72.0 * np.sin(2 * M)) / 3600.0) \
            + np.radians(1.3972 * T)
        r = (149.619 - 2.499 * np.cos(M) - 0.021 * np.cos(2 * M)) * 1e9
        x = r * np.array([np.cos(lon), np.sin(lon), 0.0])
        return _ecl_to_eq(x)

    def _moon(self, t):
        T = self._T(t)
        L0 = np.radians(218.31617 + 481267.88088 * T - 1.3972 * T)
        l = np.radians(134.96292 + 477198.86753 * T)
        lp = np.radians(357.52543 + 35999.04944 * T)
        F = np.radians(93.27283 + 483202.01873 * T)
        D = np.radians(297.85027 + 445267.11135 * T)
        a = (22640 * np.sin(l) + 769 * np.sin(2 * l) - 4586 * np.sin(l - 2 * D) + 2370 * np.sin(2 * D)
             - 668 * np.sin(lp) - 412 * np.sin(2 * F) - 212 * np.sin(2 * l - 2 * D) - 206 * np.sin(l + lp - 2 * D)
             + 192 * np.sin(l + 2 * D) - 165 * np.sin(lp - 2 * D) + 148 * np.sin(l - lp) - 125 * np.sin(D)
             - 110 * np.sin(l + lp) - 55 * np.sin(2 * F - 2 * D))
        lon = L0 + np.radians(a / 3600.0)
        b = np.radians((18520 * np.sin(F + lon - L0 + np.radians((412 * np.sin(2 * F) + 541 * np.sin(lp)) / 3600.0))
                        - 526 * np.sin(F - 2 * D) + 44 * np.sin(l + F - 2 * D) - 31 * np.sin(-l + F - 2 * D)
                        - 25 * np.sin(-2 * l + F) - 23 * np.sin(lp + F - 2 * D) + 21 * np.sin(-l + F)
                        + 11 * np.sin(-lp + F - 2 * D)) / 3600.0)
        r = (385000 - 20905 * np.cos(l) - 3699 * np.cos(2 * D - l) - 2956 * np.cos(2 * D)
             - 570 * np.cos(2 * l) + 246 * np.cos(2 * l - 2 * D) - 205 * np.cos(lp - 2 * D)
             - 171 * np.cos(l + 2 * D) - 152 * np.cos(l + lp - 2 * D)) * 1e3
        x = r * np.array([np.cos(lon) * np.cos(b), np.sin(lon) * np.cos(b), np.sin(b)])
        return _ecl_to_eq(x)

    def sun_pv(self, t):
        return self._pv_by_difference(self._sun, float(t), 600.0)

    def moon_pv(self, t):
        return self._pv_by_difference(self._moon, float(t), 60.0)


def _ecl_to_eq(x):
    c, s = np.cos(_EPS_J2000), np.sin(_EPS_J2000)
    return np.array([x[0], c * x[1] - s * x[2], s * x[1] + c * x[2]])


@functools.lru_cache(maxsize=1)
def _de421():
    import de421
    from jplephem.ephem import Ephemeris as _E
    return _E(de421)


class DE421Ephemeris(Ephemeris):
    """JPL DE421 (ICRF axes, TDB ~ TT), geocentric Sun and Moon."""

    def __init__(self, epoch: Epoch):
        super().__init__(epoch)
        self._eph = _de421()
        self._emrat = float(self._eph.EMRAT)

    def _jd(self, t):
        jd1, jd2 = (self.epoch + float(t)).jd("TT")
        return jd1 + jd2            # jplephem's legacy interface takes one float (0.02 ms resolution)

    def moon_pv(self, t):
        p, v = self._eph.position_and_velocity("moon", self._jd(t))
        return p[:, 0] * 1e3, v[:, 0] * 1e3 / 86400.0

    def sun_pv(self, t):
        jd = self._jd(t)
        ps, vs = self._eph.position_and_velocity("sun", jd)
        pe, ve = self._eph.position_and_velocity("earthmoon", jd)
        pm, vm = self._eph.position_and_velocity("moon", jd)
        f = 1.0 / (1.0 + self._emrat)
        p = ps - (pe - f * pm)
        v = vs - (ve - f * vm)
        return p[:, 0] * 1e3, v[:, 0] * 1e3 / 86400.0


class CachedEphemeris(Ephemeris):
    """Cubic Hermite interpolation of another ephemeris on fixed nodes (Sun 3600 s, Moon 600 s)."""

    def __init__(self, source: Ephemeris, sun_step: float = 3600.0, moon_step: float = 600.0):
        super().__init__(source.epoch)
        self.source = source
        self._tabs = {"sun": ({}, sun_step, source.sun_pv), "moon": ({}, moon_step, source.moon_pv)}

    def _interp(self, which, t):
        nodes, h, fn = self._tabs[which]
        k = int(np.floor(t / h))
        for kk in (k, k + 1):
            if kk not in nodes:
                nodes[kk] = fn(kk * h)
        (p0, v0), (p1, v1) = nodes[k], nodes[k + 1]
        s = t / h - k
        h00 = 2 * s ** 3 - 3 * s ** 2 + 1
        h10 = s ** 3 - 2 * s ** 2 + s
        h01 = -2 * s ** 3 + 3 * s ** 2
        h11 = s ** 3 - s ** 2
        p = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        dh00 = (6 * s ** 2 - 6 * s) / h
        dh10 = 3 * s ** 2 - 4 * s + 1
        dh01 = (-6 * s ** 2 + 6 * s) / h
        dh11 = 3 * s ** 2 - 2 * s
        v = dh00 * p0 + dh10 * v0 + dh01 * p1 + dh11 * v1
        return p, v

    def fast_tables(self, which, t0, t1):
        """(step, k0, P[k], V[k]) node table covering [t0, t1] for the compiled force model."""
        nodes, h, fn = self._tabs[which]
        lo, hi = min(t0, t1), max(t0, t1)
        k0 = int(np.floor(lo / h)) - 1
        k1 = int(np.floor(hi / h)) + 2
        for k in range(k0, k1 + 1):
            if k not in nodes:
                nodes[k] = fn(k * h)
        P = np.array([nodes[k][0] for k in range(k0, k1 + 1)])
        V = np.array([nodes[k][1] for k in range(k0, k1 + 1)])
        return h, k0, P, V

    def sun_pv(self, t):
        return self._interp("sun", float(t))

    def moon_pv(self, t):
        return self._interp("moon", float(t))

    def sun(self, t):
        return self._interp("sun", float(t))[0]

    def moon(self, t):
        return self._interp("moon", float(t))[0]


def make_ephemeris(kind: str, epoch: Epoch, cached: bool = True) -> Ephemeris:
    kind = kind.lower()
    if kind == "de421":
        src = DE421Ephemeris(epoch)
    elif kind in ("analytical", "analytic"):
        src = AnalyticalEphemeris(epoch)
    else:
        raise ValueError(f"unknown ephemeris {kind!r}: use 'de421' or 'analytical'")
    return CachedEphemeris(src) if cached else src


__all__ = ["AU", "AnalyticalEphemeris", "DE421Ephemeris", "CachedEphemeris", "make_ephemeris"]
