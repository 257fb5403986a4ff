"""Cartesian <-> osculating Keplerian and equinoctial elements.

Keplerian: (a, e, i, raan, argp, M) [m, -, rad, rad, rad, rad].  For e = 0 the
argument of perigee is set to 0 and M is the argument of latitude; for i = 0
the node is set to 0 and angles are measured from x.  The equinoctial set
(a, h, k, p, q, lam) with h = e sin(argp+raan), k = e cos(argp+raan),
p = tan(i/2) sin(raan), q = tan(i/2) cos(raan), lam = M + argp + raan is
regular for e = 0 and i = 0 (singular only at i = 180 deg).

>>> import numpy as np
>>> x = kepler_to_cartesian([7e6, 0.001, np.radians(89), 0.3, 0.2, 0.1], 3.986004415e14)
>>> np.allclose(cartesian_to_kepler(x, 3.986004415e14), [7e6, 0.001, np.radians(89), 0.3, 0.2, 0.1])
True
"""
from __future__ import annotations

import numpy as np

from models.constants import GM_EARTH

TWO_PI = 2.0 * np.pi


def solve_kepler(M, e, tol=1e-15, max_iter=50):
    """Eccentric anomaly E from M = E - e sin E (Newton, elliptic orbits)."""
    M = np.asarray(M, float)
    e = np.asarray(e, float)
    E = np.where(e < 0.8, M, np.pi * np.ones_like(M))
    for _ in range(max_iter):
        d = (E - e * np.sin(E) - M) / (1.0 - e * np.cos(E))
        E = E - d
        if np.all(np.abs(d) < tol):
            break
    return E


def true_from_mean(M, e):
    E = solve_kepler(M, e)
    return 2.0 * np.arctan2(np.sqrt(1 + e) * np.sin(E / 2), np.sqrt(1 - e) * np.cos(E / 2))


def mean_from_true(nu, e):
    E = 2.0 * np.arctan2(np.sqrt(1 - e) * np.sin(nu / 2), np.sqrt(1 + e) * np.cos(nu / 2))
    return E - e * np.sin(E)


def kepler_to_cartesian(kep, gm):
    """(a, e, i, raan, argp, M) -> state (x, y, z, vx, vy, vz); (6,) or (N,6)."""
    kep = np.asarray(kep, float)
    a, e, i, raan, argp, M = np.moveaxis(kep, -1, 0)
    if np.any(a <= 0) or np.any((e < 0) | (e >= 1)):
        raise ValueError("kepler_to_cartesian handles elliptic orbits only (a > 0, 0 <= e < 1)")
    nu = true_from_mean(M, e)
    p = a * (1 - e * e)
    r = p / (1 + e * np.cos(nu))
    u = argp + nu
    cO, sO, ci, si = np.cos(raan), np.sin(raan), np.cos(i), np.sin(i)
    cu, su = np.cos(u), np.sin(u)
    er = np.stack([cO * cu - sO * su * ci, sO * cu + cO * su * ci, su * si], -1)
    eu = np.stack([-cO * su - sO * cu * ci, -sO * su + cO * cu * ci, cu * si], -1)
    sq = np.sqrt(gm / p)
    vr = sq * e * np.sin(nu)
    vu = sq * (1 + e * np.cos(nu))
    rr = r[..., None] * er
    vv = vr[..., None] * er + vu[..., None] * eu
    return np.concatenate([rr, vv], -1)


def cartesian_to_kepler(x, gm):
    """State -> (a, e, i, raan, argp, M), conventions for e = 0 / i = 0 as in the module doc."""
    x = np.asarray(x, float)
    r, v = x[..., :3], x[..., 3:]
    rn = np.linalg.norm(r, axis=-1)
    h = np.cross(r, v)
    hn = np.linalg.norm(h, axis=-1)
    energy = 0.5 * np.sum(v * v, -1) - gm / rn
    if np.any(energy >= 0):
        raise ValueError("cartesian_to_kepler: state is not on an elliptic orbit")
    a = -gm / (2 * energy)
    evec = np.cross(v, h) / gm - r / rn[..., None]
    e = np.linalg.norm(evec, axis=-1)
    i = np.arccos(np.clip(h[..., 2] / hn, -1, 1))
    nvec = np.stack([-h[..., 1], h[..., 0], np.zeros_like(hn)], -1)
    nn = np.linalg.norm(nvec, axis=-1)
    eps = 1e-11
    equatorial = nn < eps * hn
    circular = e < eps
    raan = np.where(equatorial, 0.0, np.arctan2(nvec[..., 1], nvec[..., 0]))
    # unit vectors in the orbit plane: node line (or x axis) and its 90-deg companion
    cO, sO = np.cos(raan), np.sin(raan)
    hz = h / hn[..., None]
    node = np.stack([cO, sO, np.zeros_like(cO)], -1)
    perp = np.cross(hz, node)
    # argument of latitude of r and of the eccentricity vector
    u = np.arctan2(np.sum(r * perp, -1), np.sum(r * node, -1))
    argp = np.where(circular, 0.0, np.arctan2(np.sum(evec * perp, -1), np.sum(evec * node, -1)))
    nu = u - argp
    M = np.where(circular, nu, mean_from_true(nu, e))
    return np.stack([a, e, i, np.mod(raan, TWO_PI), np.mod(argp, TWO_PI), np.mod(M, TWO_PI)], -1)


#: the least perigee radius [m] of a physical Earth orbit (below: inside the Earth)
MIN_PERIGEE = 6.3e6


def perigee_radius(x, gm: float = GM_EARTH) -> float:
    """Perigee radius [m] of one state (m, m/s); 0 for a state that is not on an elliptic orbit.

    >>> round(perigee_radius([7e6, 0.0, 0.0, 0.0, 7546.05, 0.0], 3.986004415e14) / 1e3)
    7000
    """
    r, v = np.asarray(x[:3], float), np.asarray(x[3:6], float)
    energy = 0.5 * float(v @ v) - gm / float(np.linalg.norm(r))
    if not energy < 0.0:
        return 0.0
    a = -gm / (2.0 * energy)
    h = float(np.linalg.norm(np.cross(r, v)))
    return a * (1.0 - float(np.sqrt(max(0.0, 1.0 - h * h / (gm * a)))))


def kepler_to_equinoctial(kep):
    a, e, i, raan, argp, M = np.moveaxis(np.asarray(kep, float), -1, 0)
    lp = argp + raan
    ti = np.tan(i / 2)
    return np.stack([a, e * np.sin(lp), e * np.cos(lp), ti * np.sin(raan), ti * np.cos(raan),
                     np.mod(M + lp, TWO_PI)], -1)


def equinoctial_to_kepler(eq):
    a, h, k, p, q, lam = np.moveaxis(np.asarray(eq, float), -1, 0)
    e = np.hypot(h, k)
    i = 2 * np.arctan(np.hypot(p, q))
    raan = np.where(np.hypot(p, q) > 0, np.arctan2(p, q), 0.0)
    lp = np.where(e > 0, np.arctan2(h, k), 0.0)
    return np.stack([a, e, i, np.mod(raan, TWO_PI), np.mod(lp - raan, TWO_PI), np.mod(lam - lp, TWO_PI)], -1)


def equinoctial_to_cartesian(eq, gm):
    """Direct formulas (no Keplerian detour), regular at e = 0 and i = 0."""
    a, h, k, p, q, lam = np.moveaxis(np.asarray(eq, float), -1, 0)
    # solve generalised Kepler equation for eccentric longitude F: lam = F + h cos F - k sin F
    F = lam.copy() if np.ndim(lam) else float(lam)
    for _ in range(50):
        f = F + h * np.cos(F) - k * np.sin(F) - lam
        fp = 1 - h * np.sin(F) - k * np.cos(F)
        d = f / fp
        F = F - d
        if np.all(np.abs(d) < 1e-15):
            break
    b = 1.0 / (1.0 + np.sqrt(1.0 - h * h - k * k))
    sF, cF = np.sin(F), np.cos(F)
    X1 = a * ((1 - h * h * b) * cF + h * k * b * sF - k)
    Y1 = a * ((1 - k * k * b) * sF + h * k * b * cF - h)
    n = np.sqrt(gm / a ** 3)
    rr = a * (1 - h * sF - k * cF)
    Xd = n * a * a / rr * (h * k * b * cF - (1 - h * h * b) * sF)
    Yd = n * a * a / rr * ((1 - k * k * b) * cF - h * k * b * sF)
    s2 = 1 + p * p + q * q
    f_ = np.stack([1 - p * p + q * q, 2 * p * q, -2 * p], -1) / s2[..., None]
    g_ = np.stack([2 * p * q, 1 + p * p - q * q, 2 * q], -1) / s2[..., None]
    r = X1[..., None] * f_ + Y1[..., None] * g_
    v = Xd[..., None] * f_ + Yd[..., None] * g_
    return np.concatenate([r, v], -1)


def cartesian_to_equinoctial(x, gm):
    """Direct formulas, regular at e = 0 and i = 0."""
    x = np.asarray(x, float)
    r, v = x[..., :3], x[..., 3:]
    rn = np.linalg.norm(r, axis=-1)
    hvec = np.cross(r, v)
    w = hvec / np.linalg.norm(hvec, axis=-1)[..., None]
    p = w[..., 0] / (1 + w[..., 2])
    q = -w[..., 1] / (1 + w[..., 2])
    s2 = 1 + p * p + q * q
    f_ = np.stack([1 - p * p + q * q, 2 * p * q, -2 * p], -1) / s2[..., None]
    g_ = np.stack([2 * p * q, 1 + p * p - q * q, 2 * q], -1) / s2[..., None]
    evec = np.cross(v, hvec) / gm - r / rn[..., None]
    k = np.sum(evec * f_, -1)
    h = np.sum(evec * g_, -1)
    a = 1.0 / (2.0 / rn - np.sum(v * v, -1) / gm)
    X1 = np.sum(r * f_, -1)
    Y1 = np.sum(r * g_, -1)
    b = 1.0 / (1.0 + np.sqrt(1.0 - h * h - k * k))
    sF = h + ((1 - h * h * b) * Y1 - h * k * b * X1) / (a * np.sqrt(1 - h * h - k * k))
    cF = k + ((1 - k * k * b) * X1 - h * k * b * Y1) / (a * np.sqrt(1 - h * h - k * k))
    F = np.arctan2(sF, cF)
    lam = F + h * cF - k * sF
    return np.stack([a, h, k, p, q, np.mod(lam, TWO_PI)], -1)
