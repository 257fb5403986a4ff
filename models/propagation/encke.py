"""Encke formulation: integrate the deviation from a Keplerian reference orbit.

With r = rho + delta (rho on the reference ellipse), Battin's form avoids the
cancellation of two nearly equal central attractions:

    delta'' = -(mu / rho^3) (f(q) r + delta) + a_pert,
    q = delta . (delta - 2 r) / r^2,   f(q) = q (3 + 3q + q^2) / (1 + (1 + q)^1.5)

(GRM study eq. 2.10).  a_pert is everything but the central term.  The
reference is rectified (re-osculated) when |delta| exceeds ``rectify`` metres,
at a step boundary.  Variational equations, when asked for, are integrated in
Cowell form alongside.  Steps are stored as full states and interpolated with
quintic Hermite polynomials.
"""
from __future__ import annotations

import math

import numpy as np

from models.forces import EarthGravity, PointMass

from .references import REF_TWO_BODY, reference_state
from .multistep import propagate_abm
from .tableaux import Step


def kepler_fg(r0, v0, gm, dt, out):
    """Two-body propagation of (r0, v0) by dt with f and g functions (elliptic): out[0:6] = (r, v).
    The f and g solution is :mod:`models.propagation.references`' two-body reference."""
    ref = np.zeros(10)
    ref[:3], ref[3:6] = r0, v0
    buf = np.empty(9)
    reference_state(REF_TWO_BODY, ref, gm, float(dt), buf)
    out[:6] = buf[:6]


def _central_gm(model):
    for c in model.components:
        if isinstance(c, EarthGravity):
            return c.field.gm
        if isinstance(c, PointMass):
            return c.gm
    raise ValueError("Encke formulation needs a central body (EarthGravity or PointMass) in the force model")


class EnckeRHS:
    def __init__(self, rhs, gm, rectify=20e3):
        self.rhs = rhs
        self.gm = gm
        self.rectify_limit = rectify
        self.variational = rhs.variational
        self.ref0 = None
        self.t_ref = 0.0
        self._buf = np.empty(6)
        self.n = rhs.n

    def reference(self, t):
        kepler_fg(self.ref0[:3], self.ref0[3:], self.gm, t - self.t_ref, self._buf)
        return self._buf.copy()

    def needs_rectification(self, yd):
        return math.sqrt(yd[0] ** 2 + yd[1] ** 2 + yd[2] ** 2) > self.rectify_limit

    def rectify(self, t, full):
        """New osculating reference through the full vector at t; returns the (zero) deviation."""
        self.ref0, self.t_ref = full[:6].copy(), t
        yd = full.copy()
        yd[:6] = 0.0
        return yd

    def full(self, t, yd):
        y = yd.copy()
        y[:6] += self.reference(t)
        return y

    def __call__(self, t, yd):
        ref = self.reference(t)
        y = yd.copy()
        y[:6] += ref
        f = self.rhs(t, y)                       # Cowell derivative of the full vector
        r = y[0:3]
        d = yd[0:3]
        rho = ref[0:3]
        rn2 = r @ r
        q = d @ (d - 2.0 * r) / rn2
        fq = q * (3.0 + 3.0 * q + q * q) / (1.0 + (1.0 + q) ** 1.5)
        rhon = math.sqrt(rho @ rho)
        gm = self.gm
        a_pert = f[3:6] + gm * r / (rn2 * math.sqrt(rn2))
        out = f.copy()
        out[0:3] = yd[3:6]
        out[3:6] = -(gm / rhon ** 3) * (fq * r + d) + a_pert
        return out


def propagate_encke(prop, rhs, y0, t_start, t_end, progress=None, rectify: float = 20e3):
    """Encke propagation with dop853 (shared segment loop, events included) or abm."""
    if rhs.emp is not None:
        raise ValueError("Encke propagation does not support estimated piecewise empirical accelerations; "
                         "use the Cowell form (encke=False)")
    er = EnckeRHS(rhs, _central_gm(prop.model), rectify)
    steps = []
    y = y0.copy()
    events = prop.model.events() if prop.events else []
    h = None
    for a, b in prop._segments(t_start, t_end):
        yd = er.rectify(a, y)
        if prop.method.lower() == "abm":
            dsteps = propagate_abm(prop, er, yd, a, b, progress, segments=[(a, b)])
            for s in dsteps:
                y0f, y1f = er.full(s.t0, s.y0), er.full(s.t0 + s.h, s.y1)
                f0 = steps[-1].f1 if steps else rhs(s.t0, y0f)
                steps.append(Step(s.t0, s.h, y0f, y1f, f0, rhs(s.t0 + s.h, y1f)))
            y = steps[-1].y1.copy()
        else:
            y, h = prop._dop853_segment(er, yd, a, b, steps, events, h, progress, encke=er)
    return steps
