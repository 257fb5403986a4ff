"""Reference frames: GCRF <-> ITRF (simple rotation, GMST, IAU 2006/2000A), TEME, RTN.

Earth-rotation models are bound to a reference epoch and take times as seconds
past it, the way the propagator sees time.  Three are provided:

* :class:`ConstantRateRotation` -- Greenwich hour angle at the epoch plus a
  constant rate (the GRM study: 100.3399460 deg, 7.2921158553066e-5 rad/s).
* :class:`GMSTRotation` -- rotation about z by GMST (IAU 1982), UT1 = UTC by default.
* :class:`IAU2006Rotation` -- the CIO-based IAU 2006/2000A chain (ERFA) with
  polar motion, UT1-UTC and celestial pole offsets from the IERS Bulletin A
  table in ``astropy-iers-data`` (offline), or with all EOP set to zero.

>>> import numpy as np
>>> from models.time import Epoch
>>> rot = IAU2006Rotation(Epoch("2004-09-29T00:00:00"))
>>> r_itrf, v_itrf = rot.gcrf_to_itrf(0.0, np.array([7e6, 0, 0]), np.array([0, 7.5e3, 0]))
"""
from __future__ import annotations

import functools
import math
import os

import erfa
import numpy as np

from models.compiled import kernel_jit

from .constants import OMEGA_EARTH
from .time import Epoch

ARCSEC = np.pi / (180.0 * 3600.0)


def rot_z(theta):
    """Frame rotation about z by ``theta`` (array allowed): r' = R r, shape (...,3,3)."""
    c, s = np.cos(theta), np.sin(theta)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2)


# ----------------------------------------------------------------------------- EOP
class EarthOrientation:
    """IERS Bulletin A Earth orientation parameters (finals2000A.all).

    Interpolates linearly in time: polar motion x_p, y_p [rad], UT1-TAI [s]
    (interpolated as UT1-TAI so leap seconds do not jump), dX, dY [rad].
    """

    def __init__(self, path: str | None = None):
        if path is None:
            import astropy_iers_data
            path = os.path.join(os.path.dirname(astropy_iers_data.__file__), "data", "finals2000A.all")
        mjd, xp, yp, dut, dx, dy = [], [], [], [], [], []
        with open(path) as fh:
            for lineno, line in enumerate(fh, 1):
                if len(line) < 68 or not line[58:68].strip():
                    continue
                try:
                    mjd.append(float(line[7:15]))
                    xp.append(float(line[18:27]))
                    yp.append(float(line[37:46]))
                    dut.append(float(line[58:68]))
                    dx.append(float(line[97:106]) if line[97:106].strip() else 0.0)
                    dy.append(float(line[116:125]) if line[116:125].strip() else 0.0)
                except ValueError as exc:
                    raise ValueError(f"{path}:{lineno}: malformed EOP line {line.rstrip()!r}") from exc
        self.mjd_utc = np.array(mjd)
        self.xp = np.array(xp) * ARCSEC
        self.yp = np.array(yp) * ARCSEC
        tai_utc = np.array([erfa.dat(*erfa.jd2cal(2400000.5, m)[:3], 0.0) for m in self.mjd_utc])
        self.ut1_tai = np.array(dut) - tai_utc
        self.dx = np.array(dx) * 1e-3 * ARCSEC
        self.dy = np.array(dy) * 1e-3 * ARCSEC

    def at(self, mjd_utc):
        """(xp, yp, ut1_tai, dx, dy) at UTC MJD (array ok); outside the table: edge values."""
        m = np.asarray(mjd_utc, dtype=float)
        if np.any(m < self.mjd_utc[0]) or np.any(m > self.mjd_utc[-1]):
            raise ValueError(f"epoch MJD {np.min(m):.1f}..{np.max(m):.1f} outside the EOP table "
                             f"({self.mjd_utc[0]:.0f}..{self.mjd_utc[-1]:.0f}); use eop=None for zero EOP")
        return tuple(np.interp(m, self.mjd_utc, a) for a in (self.xp, self.yp, self.ut1_tai, self.dx, self.dy))


@functools.lru_cache(maxsize=1)
def default_eop() -> EarthOrientation:
    return EarthOrientation()


@kernel_jit
def rotation_at(t, step, k0, Q, W, U, th0, rate, M):
    """GCRF -> ITRF matrix from the rotation model's node tables (see ``fast_tables``)."""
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


@kernel_jit
def rotate_many(t, step, k0, Q, W, U, th0, rate, r, to_gcrf, out):
    """r (N,3) rotated at times t (N,) with the node tables: ITRF -> GCRF (``to_gcrf``) or back."""
    M = np.empty((3, 3))
    for n in range(t.size):
        rotation_at(t[n], step, k0, Q, W, U, th0, rate, M)
        for i in range(3):
            if to_gcrf:
                out[n, i] = M[0, i] * r[n, 0] + M[1, i] * r[n, 1] + M[2, i] * r[n, 2]
            else:
                out[n, i] = M[i, 0] * r[n, 0] + M[i, 1] * r[n, 1] + M[i, 2] * r[n, 2]


# ----------------------------------------------------------------------------- rotation models
class EarthRotation:
    """Base class: GCRF -> ITRF rotation as a function of seconds past ``epoch``."""

    omega = OMEGA_EARTH

    def __init__(self, epoch: Epoch):
        self.epoch = Epoch(epoch)

    def matrix(self, t):
        """Rotation matrix M (3,3) or (N,3,3) with r_itrf = M @ r_gcrf."""
        raise NotImplementedError

    def gcrf_to_itrf(self, t, r, v=None):
        m = self.matrix(t)
        r_i = np.einsum("...ij,...j->...i", m, r)
        if v is None:
            return r_i
        w = np.array([0.0, 0.0, self.omega])
        v_i = np.einsum("...ij,...j->...i", m, v) - np.cross(w, r_i)
        return r_i, v_i

    def itrf_to_gcrf(self, t, r, v=None):
        m = self.matrix(t)
        r_g = np.einsum("...ji,...j->...i", m, r)
        if v is None:
            return r_g
        w = np.array([0.0, 0.0, self.omega])
        v_g = np.einsum("...ji,...j->...i", m, v + np.cross(w, r))
        return r_g, v_g


def _identity_nodes(n):
    return np.repeat(np.eye(3)[None], n, axis=0)


class ConstantRateRotation(EarthRotation):
    """theta(t) = gha0 + omega * t about the z axis (no precession, nutation, polar motion)."""

    def __init__(self, epoch: Epoch, gha0_deg: float, omega: float = 7.2921158553066e-5):
        super().__init__(epoch)
        self.gha0 = np.radians(gha0_deg)
        self.omega = omega

    def matrix(self, t):
        return rot_z(self.gha0 + self.omega * np.asarray(t, dtype=float))

    def fast_tables(self, t0, t1):
        """Tables for the compiled force model: see :meth:`IAU2006Rotation.fast_tables`."""
        return 1e9, -2, _identity_nodes(5), _identity_nodes(5), np.zeros(5), self.gha0, self.omega


class GMSTRotation(EarthRotation):
    """Rotation by Greenwich mean sidereal time (IAU 1982) with UT1 = UTC + dut1."""

    def __init__(self, epoch: Epoch, dut1: float = 0.0):
        super().__init__(epoch)
        self.dut1 = dut1

    def gmst(self, t):
        e = self.epoch + np.asarray(t, dtype=float)
        jd1, jd2 = e.jd("UTC")
        return erfa.gmst82(jd1, jd2 + self.dut1 / 86400.0)

    def matrix(self, t):
        return rot_z(self.gmst(t))

    def fast_tables(self, t0, t1):
        # GMST is linear in time to 1e-15 over days: theta = theta0 + rate t
        th0 = float(self.gmst(0.0))
        d = (float(self.gmst(3600.0)) - th0) % (2.0 * math.pi)     # 0.26 rad: no wrap ambiguity
        rate = d / 3600.0
        return 1e9, -2, _identity_nodes(5), _identity_nodes(5), np.zeros(5), th0, rate


class IAU2006Rotation(EarthRotation):
    """IAU 2006/2000A, CIO based: M = W(xp, yp, s') R3(ERA) Q(X, Y, s).

    Q and W vary slowly; they are evaluated by ERFA on a grid of ``node_step``
    seconds and interpolated linearly (error below 1e-12 rad for 600 s);
    the Earth rotation angle is evaluated exactly at each time.
    ``eop=None`` sets polar motion, UT1-UTC and dX/dY to zero.
    """

    def __init__(self, epoch: Epoch, eop: EarthOrientation | None | str = "iers", node_step: float = 600.0):
        super().__init__(epoch)
        self.eop = default_eop() if eop == "iers" else eop
        self.node_step = node_step
        self._nodes: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
        self._jd_tai = None

    def _node(self, k: int):
        hit = self._nodes.get(k)
        if hit is None:
            e = self.epoch + k * self.node_step
            tt1, tt2 = e.jd("TT")
            if self.eop is not None:
                xp, yp, ut1_tai, dx, dy = self.eop.at(e.mjd("UTC"))
            else:
                xp = yp = dx = dy = 0.0
                ut1_tai = float(e.seconds_of_day("UTC") - e.seconds_of_day("TAI"))
            x, y = erfa.xy06(tt1, tt2)
            s = erfa.s06(tt1, tt2, x, y)
            q = erfa.c2ixys(x + dx, y + dy, s)
            w = erfa.pom00(xp, yp, erfa.sp00(tt1, tt2))
            hit = (q, w, float(ut1_tai))
            self._nodes[k] = hit
        return hit

    def _slow(self, t):
        """Interpolated Q, W and UT1-TAI at scalar t."""
        k = int(math.floor(t / self.node_step))
        f = t / self.node_step - k
        q0, w0, u0 = self._node(k)
        q1, w1, u1 = self._node(k + 1)
        return q0 + f * (q1 - q0), w0 + f * (w1 - w0), u0 + f * (u1 - u0)

    def era(self, t, ut1_tai):
        """Earth rotation angle (IERS 2010 eq. 5.15) at t seconds past the epoch."""
        if self._jd_tai is None:
            jd1, jd2 = self.epoch.jd("TAI")
            self._jd_tai = (float(jd1) - 2451545.0, float(jd2))
        d1, d2 = self._jd_tai
        du2 = d2 + (t + ut1_tai) / 86400.0
        # fractional part first, to keep precision: theta = 2 pi (frac(Du) + 0.7790572732640 + 0.00273781191135448 Du)
        frac = math.fmod(d1, 1.0) + math.fmod(du2, 1.0)
        du = d1 + du2
        return (2.0 * math.pi * (frac + 0.7790572732640 + 0.00273781191135448 * du)) % (2.0 * math.pi)

    def fast_tables(self, t0, t1):
        """(node_step, k0, Q[k], W[k], U[k], theta0, rate) with
        M(t) = W(t) R3(theta0 + rate (t + U(t))) Q(t), Q, W, U linear between nodes k0.."""
        lo, hi = min(t0, t1), max(t0, t1)
        k0 = int(math.floor(lo / self.node_step)) - 1
        k1 = int(math.floor(hi / self.node_step)) + 2
        nodes = [self._node(k) for k in range(k0, k1 + 1)]
        Q = np.array([n[0] for n in nodes])
        W = np.array([n[1] for n in nodes])
        U = np.array([n[2] for n in nodes])
        th0 = self.era(0.0, 0.0)
        rate = 2.0 * math.pi * 1.00273781191135448 / 86400.0
        return self.node_step, k0, Q, W, U, th0, rate

    def matrix(self, t):
        if np.ndim(t) == 0:
            t = float(t)
            q, w, u = self._slow(t)
            th = self.era(t, u)
            c, s = math.cos(th), math.sin(th)
            # W @ R3(theta) @ Q, with R3 applied by hand
            rq = np.empty((3, 3))
            rq[0] = c * q[0] + s * q[1]
            rq[1] = -s * q[0] + c * q[1]
            rq[2] = q[2]
            return w @ rq
        return self._matrices(np.asarray(t, float))

    def _matrices(self, t):
        """``matrix`` at an array of times, vectorised: the same interpolation and angle as at a scalar."""
        shape = t.shape
        t = t.ravel()
        kf = np.floor(t / self.node_step)
        f = t / self.node_step - kf
        k = kf.astype(np.int64)
        uk, inv = np.unique(np.concatenate([k, k + 1]), return_inverse=True)
        nodes = [self._node(int(kk)) for kk in uk]
        Q = np.array([n[0] for n in nodes])
        W = np.array([n[1] for n in nodes])
        U = np.array([n[2] for n in nodes])
        i0, i1 = inv[:t.size], inv[t.size:]
        fq = f[:, None, None]
        q = Q[i0] + fq * (Q[i1] - Q[i0])
        w = W[i0] + fq * (W[i1] - W[i0])
        u = U[i0] + f * (U[i1] - U[i0])
        if self._jd_tai is None:
            self.era(0.0, 0.0)
        d1, d2 = self._jd_tai
        du2 = d2 + (t + u) / 86400.0
        frac = math.fmod(d1, 1.0) + np.fmod(du2, 1.0)
        th = (2.0 * math.pi * (frac + 0.7790572732640 + 0.00273781191135448 * (d1 + du2))) % (2.0 * math.pi)
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        rq = np.empty_like(q)
        rq[:, 0] = c * q[:, 0] + s * q[:, 1]
        rq[:, 1] = -s * q[:, 0] + c * q[:, 1]
        rq[:, 2] = q[:, 2]
        return np.matmul(w, rq).reshape(shape + (3, 3))


def make_rotation(kind: str, epoch: Epoch, **kw) -> EarthRotation:
    """Factory used by job files: 'iau2006' (EOP from IERS), 'iau2006-noeop', 'gmst', 'constant'."""
    kind = kind.lower()
    if kind == "iau2006":
        return IAU2006Rotation(epoch, **kw)
    if kind in ("iau2006-noeop", "iau2006_noeop"):
        return IAU2006Rotation(epoch, eop=None, **kw)
    if kind == "gmst":
        return GMSTRotation(epoch, **kw)
    if kind == "constant":
        return ConstantRateRotation(epoch, **kw)
    raise ValueError(f"unknown Earth rotation model {kind!r}: use iau2006, iau2006-noeop, gmst or constant")


# ----------------------------------------------------------------------------- TEME
def teme_to_gcrf(epoch: Epoch, r_teme, v_teme, eop: EarthOrientation | None = None):
    """TEME (SGP4 output) to GCRF via the pseudo-Earth-fixed frame.

    r_gcrf = M_c2t^T  W  R3(GMST82(UT1)) r_teme, with the IAU 2006 chain for M_c2t.
    ``epoch`` may be an array matching the leading dimension of ``r_teme``.
    """
    r_teme = np.asarray(r_teme, float)
    v_teme = np.asarray(v_teme, float)
    ep = Epoch(epoch)
    base = ep if ep.shape == () else ep[0]
    rot = IAU2006Rotation(base, eop=eop)
    t = ep - base
    tt = np.atleast_1d(t)
    rr = np.atleast_2d(r_teme)
    vv = np.atleast_2d(v_teme)
    out_r, out_v = np.empty_like(rr), np.empty_like(vv)
    w_e = np.array([0.0, 0.0, rot.omega])
    for i, ti in enumerate(tt):
        q, w, ut1_tai = rot._slow(float(ti))
        e = base + float(ti)
        jd1, jd2 = e.jd("TAI")
        gmst = erfa.gmst82(jd1, jd2 + ut1_tai / 86400.0)
        pef_r = rot_z(gmst) @ rr[i]
        pef_v = rot_z(gmst) @ vv[i] - np.cross(w_e, pef_r)
        m = rot.matrix(ti)
        out_r[i] = m.T @ (w @ pef_r)
        out_v[i] = m.T @ (w @ pef_v + np.cross(w_e, w @ pef_r))
    if np.ndim(r_teme) == 1:
        return out_r[0], out_v[0]
    return out_r, out_v


def gcrf_to_teme(epoch: Epoch, t, r_gcrf, v_gcrf, eop: EarthOrientation | None = None, rotation=None):
    """GCRF states at times t (seconds past ``epoch``, (N,)) to TEME (the frame SGP4 works in).

    r_teme = R3(GMST82(UT1))^T W^T M_c2t r_gcrf (the inverse of :func:`teme_to_gcrf`), vectorised.
    """
    rot = rotation if rotation is not None else IAU2006Rotation(Epoch(epoch), eop=eop)
    t = np.atleast_1d(np.asarray(t, float))
    r = np.atleast_2d(np.asarray(r_gcrf, float))
    v = np.atleast_2d(np.asarray(v_gcrf, float))
    w_e = np.array([0.0, 0.0, rot.omega])
    out_r, out_v = np.empty_like(r), np.empty_like(v)
    jd1, jd2 = rot.epoch.jd("TAI")
    for i, ti in enumerate(t):
        q, w, ut1_tai = rot._slow(float(ti))
        m = rot.matrix(float(ti))
        ri = m @ r[i]
        vi = m @ v[i] - np.cross(w_e, ri)
        pef_r = w.T @ ri                               # polar motion removed: pseudo-Earth-fixed
        pef_v = w.T @ vi
        gmst = erfa.gmst82(jd1, jd2 + (ti + ut1_tai) / 86400.0)
        R = rot_z(gmst)
        out_r[i] = R.T @ pef_r
        out_v[i] = R.T @ (pef_v + np.cross(w_e, pef_r))
    return out_r, out_v


# ----------------------------------------------------------------------------- local frames
@kernel_jit
def rtn_rows(r, v, out):
    """The radial, along-track and cross-track unit vectors of one state as the rows of ``out`` (3,3)."""
    rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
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


def rtn_matrix(r, v):
    """Rows are the radial, along-track (transverse) and cross-track unit vectors (numpy, for any
    number of states; :func:`rtn_rows` is the same frame for one state inside compiled kernels).

    ``dx_rtn = rtn_matrix(r, v) @ dx_gcrf``; works on (3,) or (N,3) inputs.

    >>> rtn_matrix([7e6, 0.0, 0.0], [0.0, 7.5e3, 0.0])[1]
    array([0., 1., 0.])
    """
    r = np.asarray(r, float)
    v = np.broadcast_to(np.asarray(v, float), r.shape)
    e_r = r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = np.cross(r, v)
    e_n = h / np.linalg.norm(h, axis=-1, keepdims=True)
    return np.stack([e_r, np.cross(e_n, e_r), e_n], axis=-2)


def to_rtn(r_ref, v_ref, dx):
    """Express difference vectors ``dx`` (3,) or (N,3) in the RTN frame of (r_ref, v_ref)."""
    return np.einsum("...ij,...j->...i", rtn_matrix(r_ref, v_ref), dx)


def lvlh_matrix(r, v):
    """Local vertical local horizontal (CCSDS LVLH): z to nadir, y to negative orbit normal."""
    m = rtn_matrix(r, v)
    return np.stack([m[..., 1, :], -m[..., 2, :], -m[..., 0, :]], axis=-2)


@kernel_jit
def geodetic_point(x, y, z, a=6378137.0, f=1.0 / 298.257223563):
    """(latitude, longitude, height) of one ITRF point: Bowring's method, two iterations
    (sub-micrometre in LEO).  Compiled; the atmosphere models call it from their kernels too."""
    e2 = f * (2.0 - f)
    b = a * (1.0 - f)
    ep2 = e2 / (1.0 - e2)
    p = math.sqrt(x * x + y * y)
    lon = math.atan2(y, x)
    if p < 1e-9 * a:
        return math.copysign(math.pi / 2, z), lon, abs(z) - b
    beta = math.atan2(z, (1.0 - f) * p)
    lat = 0.0
    for _ in range(2):
        sb, cb = math.sin(beta), math.cos(beta)
        lat = math.atan2(z + ep2 * b * sb ** 3, p - e2 * a * cb ** 3)
        beta = math.atan2((1.0 - f) * math.sin(lat), math.cos(lat))
    sl, cl = math.sin(lat), math.cos(lat)
    n = a / math.sqrt(1.0 - e2 * sl * sl)
    return lat, lon, p * cl + z * sl - a * a / n


def geodetic_from_itrf(r_itrf, a=6378137.0, f=1.0 / 298.257223563):
    """Geodetic latitude, longitude [rad] and height [m] (WGS-84 by default).

    One point: :func:`geodetic_point`; arrays go to ERFA's gc2gde.

    >>> lat, lon, h = geodetic_from_itrf([6378137.0 + 500e3, 0.0, 0.0])
    >>> round(h)
    500000
    """
    r = np.asarray(r_itrf, float)
    if r.ndim > 1:
        lon, lat, h = erfa.gc2gde(a, f, r)
        return lat, lon, h
    return geodetic_point(float(r[0]), float(r[1]), float(r[2]), a, f)
