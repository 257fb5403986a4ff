"""Reference orbits of the Encke formulation, analytic in position, velocity and acceleration
(compiled, for :mod:`models.propagation.fixed_abm`'s loop and the Python Encke integrator):

* ``REF_ELEMENTS``: a secularly precessing ellipse, ``ref`` = (a, e, i, Omega0, omega0, M0,
  dOmega/dt, domega/dt, n, t_ref) (GRM Table 2.3);
* ``REF_TWO_BODY``: the two-body orbit through (r0, v0) at t_ref (f and g functions).

:func:`battin_difference` is the central-attraction difference in Battin's form (GRM eq. 2.10).

>>> import numpy as np
>>> ref = np.zeros(10); ref[:3] = (7.0e6, 0.0, 0.0); ref[3:6] = (0.0, 7546.05, 0.0)
>>> out = np.empty(9); reference_state(REF_TWO_BODY, ref, 3.986004418e14, 0.0, out)
>>> out[:3].tolist()
[7000000.0, 0.0, 0.0]
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

__all__ = ["REF_ELEMENTS", "REF_TWO_BODY", "precessing_ellipse", "reference_state", "reference_states",
           "battin_difference"]

REF_ELEMENTS = 0       #: reference kind: precessing ellipse (a, e, i, Omega0, omega0, M0, dOmega, domega, n, t_ref)
REF_TWO_BODY = 1       #: reference kind: two-body orbit through (r0, v0) at t_ref (gm)


@kernel_jit
def _kz(v, out):
    out[0] = -v[1]
    out[1] = v[0]
    out[2] = 0.0


@kernel_jit
def _rot(node, inc, argp, v, out):
    """R3(node) R1(inc) R3(argp) v: perifocal -> inertial."""
    c, s = math.cos(argp), math.sin(argp)
    x, y, z = c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]
    c, s = math.cos(inc), math.sin(inc)
    y, z = c * y - s * z, s * y + c * z
    c, s = math.cos(node), math.sin(node)
    out[0] = c * x - s * y
    out[1] = s * x + c * y
    out[2] = z


@kernel_jit
def precessing_ellipse(el, t, out):
    """Position, velocity, acceleration (out[0:9]) of a secularly precessing ellipse.

    el = (a, e, i, Omega0, omega0, M0, dOmega/dt, domega/dt, n, t_ref): the ellipse is traced
    with mean motion n (not necessarily Kepler's) while its node and perigee turn at constant
    rates.  r = R q, r' = R' q + R q', r'' = R'' q + 2 R' q' + R q'' with R = R3(Omega) R1(i)
    R3(omega) and q the in-plane Kepler motion (q'' = -n^2 a^3 q / |q|^3)."""
    a, e, inc = el[0], el[1], el[2]
    dt = t - el[9]
    node = el[3] + el[6] * dt
    argp = el[4] + el[7] * dt
    wn, wp, n = el[6], el[7], el[8]
    M = el[5] + n * dt
    E = M
    for _ in range(30):
        d = (E - e * math.sin(E) - M) / (1.0 - e * math.cos(E))
        E -= d
        if abs(d) < 1e-15:
            break
    cE, sE = math.cos(E), math.sin(E)
    b = math.sqrt(1.0 - e * e)
    q = np.array([a * (cE - e), a * b * sE, 0.0])
    edot = n / (1.0 - e * cE)
    qd = np.array([-a * sE * edot, a * b * cE * edot, 0.0])
    qn = math.sqrt(q[0] ** 2 + q[1] ** 2)
    qdd = -(n * n * a ** 3 / qn ** 3) * q
    Rq = np.empty(3)
    Rqd = np.empty(3)
    Rqdd = np.empty(3)
    _rot(node, inc, argp, q, Rq)
    _rot(node, inc, argp, qd, Rqd)
    _rot(node, inc, argp, qdd, Rqdd)
    kq = np.empty(3)
    kqd = np.empty(3)
    kkq = np.empty(3)
    _kz(q, kq)
    _kz(qd, kqd)
    _kz(kq, kkq)
    Rkq = np.empty(3)
    Rkqd = np.empty(3)
    Rkkq = np.empty(3)
    _rot(node, inc, argp, kq, Rkq)
    _rot(node, inc, argp, kqd, Rkqd)
    _rot(node, inc, argp, kkq, Rkkq)
    kRq = np.empty(3)
    kRqd = np.empty(3)
    kkRq = np.empty(3)
    kRkq = np.empty(3)
    _kz(Rq, kRq)
    _kz(Rqd, kRqd)
    _kz(kRq, kkRq)
    _kz(Rkq, kRkq)
    for i in range(3):
        out[i] = Rq[i]
        out[3 + i] = wn * kRq[i] + wp * Rkq[i] + Rqd[i]
        Rdd_q = wn * wn * kkRq[i] + 2.0 * wn * wp * kRkq[i] + wp * wp * Rkkq[i]
        Rd_qd = wn * kRqd[i] + wp * Rkqd[i]
        out[6 + i] = Rdd_q + 2.0 * Rd_qd + Rqdd[i]


@kernel_jit
def _two_body(ref, gm, t, out):
    """Two-body orbit through ref = (r0, v0, t_ref): position, velocity, acceleration (f and g)."""
    r0 = ref[0:3]
    v0 = ref[3:6]
    dt = t - ref[6]
    rn = math.sqrt(r0[0] ** 2 + r0[1] ** 2 + r0[2] ** 2)
    v2 = v0[0] ** 2 + v0[1] ** 2 + v0[2] ** 2
    a = 1.0 / (2.0 / rn - v2 / gm)
    n = math.sqrt(gm / a ** 3)
    sig = (r0[0] * v0[0] + r0[1] * v0[1] + r0[2] * v0[2]) / math.sqrt(gm * a)
    ec = 1.0 - rn / a
    dM = n * dt
    dE = dM
    for _ in range(50):
        f = dE - ec * math.sin(dE) + sig * (1.0 - math.cos(dE)) - dM
        fp = 1.0 - ec * math.cos(dE) + sig * math.sin(dE)
        d = f / fp
        dE -= d
        if abs(d) < 1e-15:
            break
    r = a * (1.0 - ec * math.cos(dE) + sig * math.sin(dE))
    F = 1.0 - a / rn * (1.0 - math.cos(dE))
    G = dt - (dE - math.sin(dE)) / n
    Fd = -math.sqrt(gm * a) / (r * rn) * math.sin(dE)
    Gd = 1.0 - a / r * (1.0 - math.cos(dE))
    for i in range(3):
        out[i] = F * r0[i] + G * v0[i]
        out[3 + i] = Fd * r0[i] + Gd * v0[i]
    f3 = -gm / r ** 3
    for i in range(3):
        out[6 + i] = f3 * out[i]


@kernel_jit
def reference_state(kind, ref, gm, t, out):
    """The reference orbit's position, velocity and acceleration at t (out[0:9])."""
    if kind == REF_ELEMENTS:
        precessing_ellipse(ref, t, out)
    else:
        _two_body(ref, gm, t, out)


@kernel_jit
def reference_states(kind, ref, gm, t, out):
    """:func:`reference_state` at many times t (n,) into out (n, 9)."""
    for i in range(t.size):
        reference_state(kind, ref, gm, t[i], out[i])


# ============================================================================ right-hand side


@kernel_jit
def battin_difference(eps, r, rs, gm, out):
    """-gm r / |r|^3 + gm rs / |rs|^3 with r = rs + eps, without cancellation (Battin's f(q))."""
    rn2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
    q = (eps[0] * (eps[0] - 2 * r[0]) + eps[1] * (eps[1] - 2 * r[1]) + eps[2] * (eps[2] - 2 * r[2])) / rn2
    fq = q * (3.0 + 3.0 * q + q * q) / (1.0 + (1.0 + q) ** 1.5)
    rsn = math.sqrt(rs[0] ** 2 + rs[1] ** 2 + rs[2] ** 2)
    g = gm / rsn ** 3
    for i in range(3):
        out[i] = -g * (fq * r[i] + eps[i])
