"""Compiled evaluation of the standard force components (numba).

The readable reference is the set of Python components in :mod:`models.forces`;
this module evaluates the same equations in one compiled call per force
evaluation, with the Earth rotation and the Sun/Moon tabulated over the
propagation span first.  :class:`FastForces` is built by
``ForceModel.prepare(t0, t1)``; components it does not know (e.g. MSIS drag)
stay in Python and are added to its result, so the fast path never changes
what is modelled.  ``tests/test_fastforce.py`` compares the two paths.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .atmosphere import ExponentialAtmosphere, GriddedMSIS, HarrisPriester
from .constants import AU, R_SUN, SOLAR_PRESSURE_1AU
from .forces import (Drag, EarthGravity, EmpiricalAcceleration, FiniteBurn, PointMass, SolarRadiationPressure,
                     ThirdBody)
from .gravity import _accel_grad_point, _accel_point

_jit = numba.njit(cache=True, fastmath={"contract", "nsz", "arcp"}, error_model="numpy")

_WGS_A = 6378137.0
_WGS_F = 1.0 / 298.257223563


# ============================================================================ tables


@_jit
def _rotation(t, step, k0, Q, W, U, th0, rate, M):
    k = int(math.floor(t / step))
    f = t / step - k
    i = k - k0
    if i < 0:
        i, f = 0, 0.0
    if i > Q.shape[0] - 2:
        i, f = Q.shape[0] - 2, 1.0
    th = th0 + rate * (t + U[i] + f * (U[i + 1] - U[i]))
    c, s = math.cos(th), math.sin(th)
    q = np.empty((3, 3))
    w = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            q[a, b] = Q[i, a, b] + f * (Q[i + 1, a, b] - Q[i, a, b])
            w[a, b] = W[i, a, b] + f * (W[i + 1, a, b] - W[i, a, b])
    rq = np.empty((3, 3))
    for b in range(3):
        rq[0, b] = c * q[0, b] + s * q[1, b]
        rq[1, b] = -s * q[0, b] + c * q[1, b]
        rq[2, b] = q[2, b]
    for a in range(3):
        for b in range(3):
            M[a, b] = w[a, 0] * rq[0, b] + w[a, 1] * rq[1, b] + w[a, 2] * rq[2, b]


@_jit
def _hermite(t, step, k0, P, V, out):
    k = int(math.floor(t / step))
    s = t / step - k
    i = k - k0
    if i < 0:
        i = 0
    if i > P.shape[0] - 2:
        i = P.shape[0] - 2
    h00 = 2 * s ** 3 - 3 * s ** 2 + 1
    h10 = s ** 3 - 2 * s ** 2 + s
    h01 = -2 * s ** 3 + 3 * s ** 2
    h11 = s ** 3 - s ** 2
    for a in range(3):
        out[a] = h00 * P[i, a] + h10 * step * V[i, a] + h01 * P[i + 1, a] + h11 * step * V[i + 1, a]


# ============================================================================ atmosphere


@_jit
def _lat_height(x, y, z):
    """Geodetic latitude and height (Bowring, two iterations)."""
    e2 = _WGS_F * (2.0 - _WGS_F)
    b = _WGS_A * (1.0 - _WGS_F)
    ep2 = e2 / (1.0 - e2)
    p = math.sqrt(x * x + y * y)
    if p < 1e-3:
        return math.copysign(math.pi / 2, z), abs(z) - b
    beta = math.atan2(z, (1.0 - _WGS_F) * p)
    lat = 0.0
    for _ in range(2):
        sb, cb = math.sin(beta), math.cos(beta)
        lat = math.atan2(z + ep2 * b * sb ** 3, p - e2 * _WGS_A * cb ** 3)
        beta = math.atan2((1.0 - _WGS_F) * math.sin(lat), math.cos(lat))
    sl, cl = math.sin(lat), math.cos(lat)
    n = _WGS_A / math.sqrt(1.0 - e2 * sl * sl)
    return lat, p * cl + z * sl - _WGS_A * _WGS_A / n


@_jit
def _height(x, y, z):
    return _lat_height(x, y, z)[1]


@_jit
def _grid_density(t, h, lat, lon, tab, par):
    """Gridded log-density (GriddedMSIS): linear in day (noon to noon), height, latitude, local time."""
    h0, dh, nh, lat0, dlat, nlat, nlst, dlst, t_since_noon0, sod0, nd = (par[0], par[1], int(par[2]), par[3],
                                                                        par[4], int(par[5]), int(par[6]),
                                                                        par[7], par[8], par[9], int(par[10]))
    x = (t + t_since_noon0) / 86400.0
    d0 = int(math.floor(x))
    fd = x - d0
    if d0 < 0:
        d0, fd = 0, 0.0
    if d0 > nd - 2:
        d0, fd = nd - 2, 1.0
    fh = (h - h0) / dh
    ih = int(math.floor(fh))
    if ih < 0:
        ih = 0
    if ih > nh - 2:
        ih = nh - 2
    fh = fh - ih
    fl = (lat - lat0) / dlat
    il = int(math.floor(fl))
    if il < 0:
        il = 0
    if il > nlat - 2:
        il = nlat - 2
    fl = min(max(fl - il, 0.0), 1.0)
    ut = ((sod0 + t) / 3600.0) % 24.0
    lst = (ut + math.degrees(lon) / 15.0) % 24.0
    fs = lst / dlst
    js = int(math.floor(fs)) % nlst
    fs = fs - math.floor(fs)
    js1 = (js + 1) % nlst
    out = 0.0
    for a, wa in ((d0, 1.0 - fd), (d0 + 1, fd)):
        for b, wb in ((ih, 1.0 - fh), (ih + 1, fh)):
            for c, wc in ((il, 1.0 - fl), (il + 1, fl)):
                base = (b * nlat + c) * nlst
                out += wa * wb * wc * ((1.0 - fs) * tab[a, base + js] + fs * tab[a, base + js1])
    return math.exp(out)


@_jit
def _density(kind, tab, par, M, r, sun, t):
    """kind 1: exponential table (H0, rho0, Hs); 2: Harris-Priester (H, min, max, hmin, hmax); 3: single exp."""
    xi = M[0, 0] * r[0] + M[0, 1] * r[1] + M[0, 2] * r[2]
    yi = M[1, 0] * r[0] + M[1, 1] * r[1] + M[1, 2] * r[2]
    zi = M[2, 0] * r[0] + M[2, 1] * r[1] + M[2, 2] * r[2]
    if kind == 4:
        lat, hh = _lat_height(xi, yi, zi)
        return _grid_density(t, hh, lat, math.atan2(yi, xi), tab, par)
    h = _height(xi, yi, zi)
    if kind == 3:
        return par[0] * math.exp(-(h - par[1]) / par[2])
    n = tab.shape[0]
    if kind == 1:
        i = 0
        while i < n - 1 and tab[i + 1, 0] <= h:
            i += 1
        return tab[i, 1] * math.exp(-(h - tab[i, 0]) / tab[i, 2])
    # Harris-Priester
    if h <= tab[0, 0] or h >= tab[n - 1, 0]:
        return 0.0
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
    ra = math.atan2(sun[1], sun[0])
    dec = math.atan2(sun[2], math.sqrt(sun[0] ** 2 + sun[1] ** 2))
    lag = par[1]
    ux = math.cos(dec) * math.cos(ra + lag)
    uy = math.cos(dec) * math.sin(ra + lag)
    uz = math.sin(dec)
    rn = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    cpsi2 = 0.5 + 0.5 * (r[0] * ux + r[1] * uy + r[2] * uz) / rn
    if cpsi2 < 0.0:
        cpsi2 = 0.0
    return dmin + (dmax - dmin) * cpsi2 ** (par[0] / 2.0)


# ============================================================================ geometry helpers


@_jit
def _shadow(r, sun, r_earth):
    dx, dy, dz = sun[0] - r[0], sun[1] - r[1], sun[2] - r[2]
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    rn = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    a = math.asin(min(R_SUN / dn, 1.0))
    b = math.asin(min(r_earth / rn, 1.0))
    cc = -(r[0] * dx + r[1] * dy + r[2] * dz) / (rn * dn)
    c = math.acos(max(-1.0, min(1.0, cc)))
    if c >= a + b:
        return 1.0
    if c <= b - a:
        return 0.0
    if c <= a - b:
        return 1.0 - (b * b) / (a * a)
    x = (c * c + a * a - b * b) / (2 * c)
    y = math.sqrt(max(a * a - x * x, 0.0))
    area = a * a * math.acos(max(-1.0, min(1.0, x / a))) + b * b * math.acos(max(-1.0, min(1.0, (c - x) / b))) - c * y
    return 1.0 - area / (math.pi * a * a)


@_jit
def _rtn(r, v, out):
    """out rows R, T, N."""
    rn = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    hx = r[1] * v[2] - r[2] * v[1]
    hy = r[2] * v[0] - r[0] * v[2]
    hz = r[0] * v[1] - r[1] * v[0]
    hn = math.sqrt(hx * hx + hy * hy + hz * hz)
    for a in range(3):
        out[0, a] = r[a] / rn
    out[2, 0], out[2, 1], out[2, 2] = hx / hn, hy / hn, hz / hn
    out[1, 0] = out[2, 1] * out[0, 2] - out[2, 2] * out[0, 1]
    out[1, 1] = out[2, 2] * out[0, 0] - out[2, 0] * out[0, 2]
    out[1, 2] = out[2, 0] * out[0, 1] - out[2, 1] * out[0, 0]


@_jit
def _arg_lat(R):
    """(cos u, sin u) of the argument of latitude from the RTN rows R (node = z x h)."""
    nx, ny = -R[2, 1], R[2, 0]
    nn = math.sqrt(nx * nx + ny * ny)
    if nn < 1e-12:
        nx, ny, nn = 1.0, 0.0, 1.0
    nx /= nn
    ny /= nn
    cu = R[0, 0] * nx + R[0, 1] * ny
    # (h x node) . r_hat
    px = -R[2, 2] * ny
    py = R[2, 2] * nx
    pz = R[2, 0] * ny - R[2, 1] * nx
    su = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz
    return cu, su


@_jit
def _mass(t, m0, bmass):
    m = m0
    for k in range(bmass.shape[0]):
        t0, t1, mdot = bmass[k, 0], bmass[k, 1], bmass[k, 2]
        if t > t0:
            m -= mdot * (min(t, t1) - t0)
    return m


@_jit
def _local(t, r, v, bt, bmode, bframe, bvec, m, eint, evals, eharm, out, kb, ke):
    """Burn + empirical acceleration at (t, r, v) into out; kb/ke: active burn indices / interval (-1)."""
    out[0] = out[1] = out[2] = 0.0
    R = np.empty((3, 3))
    have_rtn = False
    for k in range(bt.shape[0]):
        kb[k] = 0
        if bt[k, 0] <= t < bt[k, 1]:
            kb[k] = 1
            s = 1.0 if bmode[k] == 0 else 1.0 / m
            if bframe[k] == 0:
                if not have_rtn:
                    _rtn(r, v, R)
                    have_rtn = True
                for a in range(3):
                    out[a] += s * (R[0, a] * bvec[k, 0] + R[1, a] * bvec[k, 1] + R[2, a] * bvec[k, 2])
            else:
                for a in range(3):
                    out[a] += s * bvec[k, a]
    ke[0] = -1
    for k in range(eint.shape[0]):
        if eint[k, 0] <= t < eint[k, 1]:
            ke[0] = k
            if not have_rtn:
                _rtn(r, v, R)
                have_rtn = True
            cu, su = _arg_lat(R) if eharm else (0.0, 0.0)
            for ax in range(3):
                val = evals[k, ax]
                if eharm:
                    val += evals[k, 3 + ax] * cu + evals[k, 6 + ax] * su
                for a in range(3):
                    out[a] += R[ax, a] * val
            break
    return have_rtn


# ============================================================================ main kernel


@_jit
def _evaluate(t, t_sw, r, v, want_partials,
              rot_step, rot_k0, RQ, RW, RU, th0, rate, omega,
              sstep, sk0, SP, SV, mstep, mk0, MP, MV,
              g_on, gm, gR, gN, gM, off, rec, ca, cg, pm_gm, sun_gm, moon_gm,
              dkind, dtab, dpar, cd, darea, ds_t, ds_v,
              s_on, cr, sarea, s_shadow, r_earth,
              m0, bmass, bt, bmode, bframe, bvec, eint, evals, eharm,
              a_out, Ar, Av, dcd, dcr, rtn_out, cu_su):
    for i in range(3):
        a_out[i] = 0.0
        for j in range(3):
            Ar[i, j] = 0.0
            Av[i, j] = 0.0
    M = np.empty((3, 3))
    _rotation(t, rot_step, rot_k0, RQ, RW, RU, th0, rate, M)
    sun = np.empty(3)
    moon = np.empty(3)
    if sun_gm != 0.0 or s_on or dkind == 2:
        _hermite(t, sstep, sk0, SP, SV, sun)
    if moon_gm != 0.0:
        _hermite(t, mstep, mk0, MP, MV, moon)
    m = _mass(t, m0, bmass)
    rn2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
    rn = math.sqrt(rn2)
    # ---------------- gravity field (ITRF)
    if g_on:
        ri = np.empty(3)
        for i in range(3):
            ri[i] = M[i, 0] * r[0] + M[i, 1] * r[1] + M[i, 2] * r[2]
        gi = np.empty(3)
        if want_partials:
            H = np.empty((3, 3))
            _accel_grad_point(ri[0], ri[1], ri[2], gm, gR, gN, gM, off, rec, ca, cg, gi, H)
            HM = np.empty((3, 3))
            for i in range(3):
                for j in range(3):
                    HM[i, j] = H[i, 0] * M[0, j] + H[i, 1] * M[1, j] + H[i, 2] * M[2, j]
            for i in range(3):
                for j in range(3):
                    Ar[i, j] += M[0, i] * HM[0, j] + M[1, i] * HM[1, j] + M[2, i] * HM[2, j]
        else:
            _accel_point(ri[0], ri[1], ri[2], gm, gR, gN, gM, off, rec, ca, gi)
        for i in range(3):
            a_out[i] += M[0, i] * gi[0] + M[1, i] * gi[1] + M[2, i] * gi[2]
    if pm_gm != 0.0:
        f = -pm_gm / (rn2 * rn)
        for i in range(3):
            a_out[i] += f * r[i]
        if want_partials:
            for i in range(3):
                for j in range(3):
                    Ar[i, j] += f * ((1.0 if i == j else 0.0) - 3.0 * r[i] * r[j] / rn2)
    # ---------------- third bodies
    for body in range(2):
        gmb = sun_gm if body == 0 else moon_gm
        if gmb == 0.0:
            continue
        s = sun if body == 0 else moon
        d0, d1, d2 = s[0] - r[0], s[1] - r[1], s[2] - r[2]
        dn2 = d0 * d0 + d1 * d1 + d2 * d2
        dn = math.sqrt(dn2)
        sn = math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2)
        fd = gmb / (dn2 * dn)
        fs = gmb / (sn ** 3)
        a_out[0] += fd * d0 - fs * s[0]
        a_out[1] += fd * d1 - fs * s[1]
        a_out[2] += fd * d2 - fs * s[2]
        if want_partials:
            dd = (d0, d1, d2)
            for i in range(3):
                for j in range(3):
                    Ar[i, j] += fd * (3.0 * dd[i] * dd[j] / dn2 - (1.0 if i == j else 0.0))
    # ---------------- drag
    for i in range(3):
        dcd[i] = 0.0
        dcr[i] = 0.0
    if dkind != 0:
        rho = _density(dkind, dtab, dpar, M, r, sun, t)
        if rho > 0.0:
            wx, wy, wz = omega * M[2, 0], omega * M[2, 1], omega * M[2, 2]
            vr0 = v[0] - (wy * r[2] - wz * r[1])
            vr1 = v[1] - (wz * r[0] - wx * r[2])
            vr2 = v[2] - (wx * r[1] - wy * r[0])
            vn = math.sqrt(vr0 * vr0 + vr1 * vr1 + vr2 * vr2)
            area = darea
            if ds_t.shape[0] > 0:
                area = darea * np.interp(t, ds_t, ds_v)
            k = 0.5 * cd * area / m
            vr = (vr0, vr1, vr2)
            for i in range(3):
                a_out[i] += -k * rho * vn * vr[i]
                dcd[i] = -0.5 * area / m * rho * vn * vr[i]
            if want_partials:
                dv = np.empty((3, 3))
                for i in range(3):
                    for j in range(3):
                        dv[i, j] = -k * rho * (vn * (1.0 if i == j else 0.0) + vr[i] * vr[j] / vn)
                        Av[i, j] += dv[i, j]
                # d v_rel / d r = -[w x]
                wxm = ((0.0, -wz, wy), (wz, 0.0, -wx), (-wy, wx, 0.0))
                h = 50.0
                rp = np.empty(3)
                grad = np.empty(3)
                for j in range(3):
                    for i in range(3):
                        rp[i] = r[i]
                    rp[j] = r[j] + h
                    dp_ = _density(dkind, dtab, dpar, M, rp, sun, t)
                    rp[j] = r[j] - h
                    dm_ = _density(dkind, dtab, dpar, M, rp, sun, t)
                    grad[j] = (dp_ - dm_) / (2 * h)
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for l in range(3):
                            acc -= dv[i, l] * wxm[l][j]
                        Ar[i, j] += acc - k * vn * vr[i] * grad[j]
    # ---------------- SRP
    if s_on:
        d0, d1, d2 = r[0] - sun[0], r[1] - sun[1], r[2] - sun[2]
        dn2 = d0 * d0 + d1 * d1 + d2 * d2
        dn = math.sqrt(dn2)
        nu = _shadow(r, sun, r_earth) if s_shadow else 1.0
        f = nu * SOLAR_PRESSURE_1AU * AU * AU * sarea / m / (dn2 * dn)
        dd = (d0, d1, d2)
        for i in range(3):
            a_out[i] += cr * f * dd[i]
            dcr[i] = f * dd[i]
        if want_partials:
            for i in range(3):
                for j in range(3):
                    Ar[i, j] += cr * f * ((1.0 if i == j else 0.0) - 3.0 * dd[i] * dd[j] / dn2)
    # ---------------- burns and empirical accelerations (RTN-dependent: partials by differences)
    if bt.shape[0] + eint.shape[0] > 0:
        loc = np.empty(3)
        kb = np.empty(max(bt.shape[0], 1), np.int64)
        ke = np.empty(1, np.int64)
        uses_rtn = _local(t_sw, r, v, bt, bmode, bframe, bvec, m, eint, evals, eharm, loc, kb, ke)
        for i in range(3):
            a_out[i] += loc[i]
        if want_partials:
            _rtn(r, v, rtn_out)
            cu_su[2] = ke[0]
            if eharm and ke[0] >= 0:
                cu_su[0], cu_su[1] = _arg_lat(rtn_out)
            if uses_rtn:
                lp = np.empty(3)
                lm = np.empty(3)
                rp = np.empty(3)
                for j in range(6):
                    hstep = 10.0 if j < 3 else 0.01
                    for sgn in range(2):
                        for i in range(3):
                            rp[i] = r[i] if j < 3 else v[i]
                        rp[j % 3] += hstep if sgn == 0 else -hstep
                        if j < 3:
                            _local(t_sw, rp, v, bt, bmode, bframe, bvec, m, eint, evals, eharm, lp if sgn == 0 else lm, kb, ke)
                        else:
                            _local(t_sw, r, rp, bt, bmode, bframe, bvec, m, eint, evals, eharm, lp if sgn == 0 else lm, kb, ke)
                    for i in range(3):
                        if j < 3:
                            Ar[i, j] += (lp[i] - lm[i]) / (2 * hstep)
                        else:
                            Av[i, j - 3] += (lp[i] - lm[i]) / (2 * hstep)
                _local(t_sw, r, v, bt, bmode, bframe, bvec, m, eint, evals, eharm, loc, kb, ke)
    return m


# ============================================================================ driver


class FastForces:
    """The compiled counterpart of a ForceModel over a time span.

    ``acceleration(t, r, v)`` and ``partials(t, r, v)`` return exactly what the
    Python ``ForceModel`` methods return (to rounding), parameter columns in
    ``model.estimated_parameters()`` order.
    """

    def __init__(self, model, t0, t1):
        self.model = model
        comps = model.components
        self.python_components = []
        rot = model.rotation
        self.rot = rot.fast_tables(t0, t1)
        self.omega = float(rot.omega)
        eph = model.ephemeris
        if eph is not None and not hasattr(eph, "fast_tables"):
            from .ephemeris import CachedEphemeris
            eph = CachedEphemeris(eph)
        dummy = (1e9, -2, np.zeros((5, 3)), np.zeros((5, 3)))
        self.sun_tab = eph.fast_tables("sun", t0, t1) if eph is not None else dummy
        self.moon_tab = eph.fast_tables("moon", t0, t1) if eph is not None else dummy
        self.gravity = None
        self.pm_gm = 0.0
        self.sun_gm = self.moon_gm = 0.0
        self.drag = None
        self.srp = None
        self.burns = []
        self.empirical = None
        for c in comps:
            if isinstance(c, EarthGravity) and self.gravity is None:
                self.gravity = c
            elif isinstance(c, PointMass) and self.pm_gm == 0.0:
                self.pm_gm = c.gm
            elif isinstance(c, ThirdBody) and c.body == "sun" and self.sun_gm == 0.0:
                self.sun_gm = c.gm
            elif isinstance(c, ThirdBody) and c.body == "moon" and self.moon_gm == 0.0:
                self.moon_gm = c.gm
            elif (isinstance(c, Drag) and self.drag is None and c.area_function is None
                  and isinstance(c.atmosphere, (HarrisPriester, ExponentialAtmosphere, GriddedMSIS))):
                self.drag = c
            elif isinstance(c, SolarRadiationPressure) and self.srp is None:
                self.srp = c
            elif isinstance(c, FiniteBurn):
                self.burns.append(c)
            elif isinstance(c, EmpiricalAcceleration) and self.empirical is None:
                self.empirical = c
            else:
                self.python_components.append(c)
        self._static()
        self.refresh()

    def _static(self):
        sc = self.model.spacecraft
        self.m0 = sc.mass0 if sc is not None else 1.0
        d = self.drag
        if d is None:
            self.dkind, self.dtab, self.dpar = 0, np.zeros((1, 5)), np.zeros(3)
        else:
            atm = d.atmosphere
            if isinstance(atm, GriddedMSIS):
                self.dkind = 4
                self.dtab, self.dpar = atm.fast_table()
            elif isinstance(atm, HarrisPriester):
                self.dkind = 2
                hmin = np.append(atm._hmin, atm._hmin[-1])
                hmax = np.append(atm._hmax, atm._hmax[-1])
                self.dtab = np.ascontiguousarray(np.stack([atm._H, atm._MIN, atm._MAX, hmin, hmax], 1))
                self.dpar = np.array([atm.n, atm.lag, 0.0])
            elif atm.single is not None:
                self.dkind, self.dtab, self.dpar = 3, np.zeros((1, 5)), np.array(atm.single)
            else:
                self.dkind = 1
                self.dtab = np.ascontiguousarray(np.stack([atm._H0, atm._RHO0, atm._HS, atm._HS, atm._HS], 1))
                self.dpar = np.zeros(3)
        self.estimated = self.model.estimated_parameters()

    def refresh(self):
        """Re-read parameter values (call after an estimator changed them)."""
        g = self.gravity
        if g is not None:
            if g.parameters:
                g._sync()
            f = g.field
            self.gargs = (True, f.gm, f.radius, f.degree, f.order) + tuple(f.tables)
        else:
            z = np.zeros((1, 6))
            self.gargs = (False, 0.0, 1.0, 0, 0, np.zeros(3, np.int64), np.zeros((1, 2)), z, z)
        d = self.drag
        self.cd = d.cd.value if d else 0.0
        self.darea = d.sc.drag_area if d else 0.0
        if d is not None and d.area_scale is not None:
            self.ds_t, self.ds_v = (np.ascontiguousarray(x) for x in d.area_scale)
        else:
            self.ds_t, self.ds_v = np.zeros(0), np.zeros(0)
        s = self.srp
        self.sargs = ((True, s.cr.value, s.sc.srp_area, s.shadow, s.r_earth) if s else (False, 0.0, 0.0, False, 6378137.0))
        nb = len(self.burns)
        self.bmass = np.zeros((nb, 3))
        self.bt = np.zeros((nb, 2))
        self.bmode = np.zeros(nb, np.int64)
        self.bframe = np.zeros(nb, np.int64)
        self.bvec = np.zeros((nb, 3))
        for k, b in enumerate(self.burns):
            self.bt[k] = (b.t0, b.t1)
            self.bmode[k] = 0 if b.impulsive else 1
            self.bframe[k] = 0 if b.frame == "RTN" else 1
            self.bvec[k] = b._vector()
            if b.mode == "thrust" and b.isp is not None:
                self.bmass[k] = (b.t0, b.t1, b.parameters[0].value / (b.isp * 9.80665))
        e = self.empirical
        if e is not None:
            self.eint = np.array(e.intervals, float).reshape(-1, 2)
            vals = np.array([p.value for p in e.parameters]).reshape(len(e.intervals), e.nterms)
            self.evals = np.zeros((len(e.intervals), 9))
            self.evals[:, :e.nterms] = vals
            self.eharm = e.harmonic
        else:
            self.eint, self.evals, self.eharm = np.zeros((0, 2)), np.zeros((0, 9)), False
        # other burns' mass flow (all spacecraft burns count, even ones not in this model)
        sc = self.model.spacecraft
        if sc is not None:
            extra = [b for b in sc.burns if b not in self.burns and b.mode == "thrust" and b.isp is not None]
            if extra:
                self.bmass = np.vstack([self.bmass] + [[(b.t0, b.t1, b.parameters[0].value / (b.isp * 9.80665))] for b in extra])

    def _call(self, t, r, v, want):
        a = np.empty(3)
        Ar = np.empty((3, 3))
        Av = np.empty((3, 3))
        dcd = np.empty(3)
        dcr = np.empty(3)
        rtn = np.zeros((3, 3))
        cusu = np.zeros(3)
        rs, rk, RQ, RW, RU, th0, rate = self.rot
        ss, sk, SP, SV = self.sun_tab
        ms, mk, MP, MV = self.moon_tab
        m = _evaluate(t, self.model.switch_clock(t), r, v, want, rs, rk, RQ, RW, RU, th0, rate, self.omega,
                      ss, sk, SP, SV, ms, mk, MP, MV,
                      *self.gargs, self.pm_gm, self.sun_gm, self.moon_gm,
                      self.dkind, self.dtab, self.dpar, self.cd, self.darea, self.ds_t, self.ds_v,
                      *self.sargs, self.m0, self.bmass, self.bt, self.bmode, self.bframe, self.bvec,
                      self.eint, self.evals, self.eharm, a, Ar, Av, dcd, dcr, rtn, cusu)
        return a, Ar, Av, dcd, dcr, rtn, cusu, m

    def acceleration(self, t, r, v):
        a = self._call(t, r, v, False)[0]
        if self.python_components:
            env = self.model.environment(t, r, v)
            for c in self.python_components:
                a = a + c.acceleration(env)
        return a

    def partials(self, t, r, v, params=None):
        """(a, A_r, A_v, A_p); A_p columns for ``params`` (default: all estimated parameters)."""
        a, Ar, Av, dcd, dcr, rtn, cusu, m = self._call(t, r, v, True)
        cols = []
        env = None
        wanted = self.estimated if params is None else params
        for p in wanted:
            cols.append(self._column(p, t, r, v, dcd, dcr, rtn, cusu, m))
        if self.python_components:
            env = self.model.environment(t, r, v)
            extra = {}
            for c in self.python_components:
                ac, dr, dv, dp = c.partials(env)
                a = a + ac
                Ar = Ar + dr
                Av = Av + dv
                for k, p in enumerate(c.parameters):
                    extra[id(p)] = dp[:, k]
            cols = [extra.get(id(p), col) if col is None else col for p, col in zip(wanted, cols)]
        Ap = np.stack(cols, axis=1) if cols else np.zeros((3, 0))
        return a, Ar, Av, Ap

    def _column(self, p, t, r, v, dcd, dcr, rtn, cusu, m):
        owner = self._owner(p)
        if owner is None:
            return None
        kind, comp, idx = owner
        if kind == "cd":
            return dcd.copy()
        if kind == "cr":
            return dcr.copy()
        if kind == "grav":
            ri = None
            M = self.model.rotation.matrix(t)
            return M.T @ comp.field.coefficient_partials(M @ r, [comp._coeffs[idx]])[:, 0]
        if kind == "burn":
            if not comp.active(self.model.switch_clock(t)):
                return np.zeros(3)
            axes = rtn.T if comp.frame == "RTN" else np.eye(3)
            if comp.mode == "dv":
                return axes[:, idx] / comp.duration
            if comp.mode == "dv_along":
                return axes @ comp.direction / comp.duration
            k = (min(t, comp.t1) - comp.t0) / (comp.isp * 9.80665) if comp.isp is not None else 0.0
            return axes @ comp.direction / m * (1.0 + comp.parameters[0].value * k / m)
        if kind == "emp":
            k_int, term = divmod(idx, comp.nterms)
            if int(cusu[2]) != k_int:
                return np.zeros(3)
            axis = term % 3
            col = rtn[axis].copy()
            if term >= 6:
                col *= cusu[1]
            elif term >= 3:
                col *= cusu[0]
            return col
        return None

    def _owner(self, p):
        cache = getattr(self, "_owners", None)
        if cache is None:
            cache = self._owners = {}
            if self.drag is not None:
                cache[id(self.drag.cd)] = ("cd", self.drag, 0)
            if self.srp is not None:
                cache[id(self.srp.cr)] = ("cr", self.srp, 0)
            if self.gravity is not None:
                for i, q in enumerate(self.gravity.parameters):
                    cache[id(q)] = ("grav", self.gravity, i)
            for b in self.burns:
                for i, q in enumerate(b.parameters):
                    cache[id(q)] = ("burn", b, i)
            if self.empirical is not None:
                for i, q in enumerate(self.empirical.parameters):
                    cache[id(q)] = ("emp", self.empirical, i)
        return cache.get(id(p))
