"""Acceleration components and the ForceModel that sums them.

A component implements ``acceleration(env)`` and ``partials(env)``; the
latter returns ``(a, da_dr, da_dv, da_dp)`` with ``da_dp`` of shape
(3, len(component.parameters)).  ``env`` is an :class:`Environment`: time,
GCRF state and lazily computed shared quantities (Earth rotation matrix,
ITRF position, Sun, Moon, spacecraft mass), so that the Sun or the rotation
matrix are computed once per evaluation however many forces use them.

Adding a force: subclass :class:`ForceComponent`, list its :class:`Parameter`
objects in ``self.parameters``, implement ``acceleration`` (and ``partials``;
the base class falls back to central differences, fine for small terms), and
``switch_times`` / ``events`` if it is discontinuous.
"""
from __future__ import annotations

import math

import numpy as np

from .constants import AU, G0, GM_MOON, GM_SUN, R_SUN, SOLAR_PRESSURE_1AU
from .frames import EarthRotation, rtn_matrix
from .gravity import GravityField, _accel_grad_point, _accel_point
from .parameters import Parameter


class ReentryError(RuntimeError):
    """The trajectory went below the Earth's surface (or became non-finite)."""


class Spacecraft:
    """Mass and areas; mass decreases analytically during thrust-mode burns with an Isp."""

    def __init__(self, mass: float, drag_area: float = 1.0, srp_area: float | None = None, name: str = "sat"):
        if mass <= 0:
            raise ValueError("spacecraft mass must be positive")
        self.mass0 = float(mass)
        self.drag_area = float(drag_area)
        self.srp_area = float(drag_area if srp_area is None else srp_area)
        self.name = name
        self.burns: list[FiniteBurn] = []

    def mass(self, t: float) -> float:
        m = self.mass0
        for b in self.burns:
            m -= b.mass_used(t)
        return m


class Environment:
    """Per-evaluation shared quantities, computed on first use."""

    __slots__ = ("t", "r", "v", "model", "_m", "_ri", "_sun", "_moon", "_mass")

    @property
    def t_switch(self):
        """Time for on/off decisions: t nudged inside the segment being integrated."""
        return self.model.switch_clock(self.t)

    def __init__(self, model, t, r, v):
        self.t, self.r, self.v, self.model = t, r, v, model
        self._m = self._ri = self._sun = self._moon = self._mass = None

    @property
    def rot(self):
        if self._m is None:
            self._m = self.model.rotation.matrix(self.t)
        return self._m

    @property
    def r_itrf(self):
        if self._ri is None:
            self._ri = self.rot @ self.r
        return self._ri

    @property
    def sun(self):
        if self._sun is None:
            self._sun = self.model.ephemeris.sun(self.t)
        return self._sun

    @property
    def moon(self):
        if self._moon is None:
            self._moon = self.model.ephemeris.moon(self.t)
        return self._moon

    @property
    def mass(self):
        if self._mass is None:
            sc = self.model.spacecraft
            self._mass = sc.mass(self.t) if sc is not None else 1.0
        return self._mass

    def replaced(self, r=None, v=None):
        e = Environment(self.model, self.t, self.r if r is None else r, self.v if v is None else v)
        e._m, e._sun, e._moon, e._mass = self._m, self._sun, self._moon, self._mass
        return e


class ForceComponent:
    name = "force"

    def __init__(self):
        self.parameters: list[Parameter] = []

    def acceleration(self, env: Environment) -> np.ndarray:
        raise NotImplementedError

    def partials(self, env: Environment):
        """Default: central differences in r (1 m), v (1 mm/s) and the parameters (their scale)."""
        a = self.acceleration(env)
        dr = np.empty((3, 3))
        dv = np.empty((3, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            dr[:, k] = (self.acceleration(env.replaced(r=env.r + e)) - self.acceleration(env.replaced(r=env.r - e))) / 2.0
            e[k] = 1e-3
            dv[:, k] = (self.acceleration(env.replaced(v=env.v + e)) - self.acceleration(env.replaced(v=env.v - e))) / 2e-3
        dp = np.empty((3, len(self.parameters)))
        for k, p in enumerate(self.parameters):
            v0 = p.value
            h = p.scale * 1e-3
            p.value = v0 + h
            ap = self.acceleration(env)
            p.value = v0 - h
            am = self.acceleration(env)
            p.value = v0
            dp[:, k] = (ap - am) / (2 * h)
        return a, dr, dv, dp

    def switch_times(self) -> list[float]:
        return []

    def events(self) -> list:
        """Event functions g(t, r, v, env) whose sign changes mark discontinuities in derivatives."""
        return []


# ============================================================================ gravity


class EarthGravity(ForceComponent):
    """Central body plus spherical harmonics, evaluated in ITRF.

    ``estimate``: list of ('C'|'S', n, m) coefficients exposed as parameters
    (values are the field's; the partials are analytic, the field is linear in them).
    """
    name = "gravity"

    def __init__(self, field: GravityField, estimate=()):
        super().__init__()
        self.field = field
        self._coeffs = [(k.upper(), int(n), int(m)) for k, n, m in estimate]
        for kind, n, m in self._coeffs:
            val = (field.C if kind == "C" else field.S)[n, m]
            self.parameters.append(Parameter(f"gravity.{kind}{n},{m}", val, scale=1e-9))
        self._applied = [p.value for p in self.parameters]
        self._buf = np.empty(3)
        self._hess = np.empty((3, 3))

    def _sync(self):
        vals = [p.value for p in self.parameters]
        if vals != self._applied:
            self.field = self.field.with_coefficients({c: v for c, v in zip(self._coeffs, vals)})
            self._applied = vals

    def acceleration(self, env):
        if self.parameters:
            self._sync()
        f = self.field
        off, rec, ca, _ = f.tables
        ri = env.r_itrf
        _accel_point(ri[0], ri[1], ri[2], f.gm, f.radius, f.degree, f.order, off, rec, ca, self._buf)
        return env.rot.T @ self._buf

    def partials(self, env):
        if self.parameters:
            self._sync()
        f = self.field
        off, rec, ca, cg = f.tables
        ri = env.r_itrf
        _accel_grad_point(ri[0], ri[1], ri[2], f.gm, f.radius, f.degree, f.order, off, rec, ca, cg,
                          self._buf, self._hess)
        M = env.rot
        a = M.T @ self._buf
        dr = M.T @ self._hess @ M
        if self._coeffs:
            dp = M.T @ f.coefficient_partials(ri, self._coeffs)
        else:
            dp = np.zeros((3, 0))
        return a, dr, np.zeros((3, 3)), dp


class PointMass(ForceComponent):
    """Central two-body attraction only (for tests and Encke references)."""
    name = "point_mass"

    def __init__(self, gm: float):
        super().__init__()
        self.gm = gm

    def acceleration(self, env):
        r = env.r
        rn = math.sqrt(r @ r)
        return -self.gm * r / rn ** 3

    def partials(self, env):
        r = env.r
        rn = math.sqrt(r @ r)
        a = -self.gm * r / rn ** 3
        dr = -self.gm / rn ** 3 * (np.eye(3) - 3.0 * np.outer(r, r) / rn ** 2)
        return a, dr, np.zeros((3, 3)), np.zeros((3, 0))


# ============================================================================ third bodies


class ThirdBody(ForceComponent):
    """Point-mass Sun or Moon, with the indirect (Earth-acceleration) term."""

    def __init__(self, body: str, gm: float | None = None):
        super().__init__()
        body = body.lower()
        if body not in ("sun", "moon"):
            raise ValueError(f"third body must be 'sun' or 'moon', not {body!r}")
        self.body = body
        self.name = f"third_body.{body}"
        self.gm = gm if gm is not None else (GM_SUN if body == "sun" else GM_MOON)

    def _pos(self, env):
        return env.sun if self.body == "sun" else env.moon

    def acceleration(self, env):
        s = self._pos(env)
        d = s - env.r
        dn = math.sqrt(d @ d)
        sn = math.sqrt(s @ s)
        return self.gm * (d / dn ** 3 - s / sn ** 3)

    def partials(self, env):
        s = self._pos(env)
        d = s - env.r
        dn = math.sqrt(d @ d)
        sn = math.sqrt(s @ s)
        a = self.gm * (d / dn ** 3 - s / sn ** 3)
        dr = self.gm / dn ** 3 * (3.0 * np.outer(d, d) / dn ** 2 - np.eye(3))
        return a, dr, np.zeros((3, 3)), np.zeros((3, 0))


# ============================================================================ drag


class Drag(ForceComponent):
    """a = -1/2 Cd A/m rho |v_rel| v_rel, co-rotating atmosphere; Cd is a parameter.

    ``area_function(env) -> area`` may replace the fixed drag area (e.g. an
    attitude-dependent cross-section).
    """
    name = "drag"

    def __init__(self, atmosphere, spacecraft: Spacecraft, cd: float = 2.3, area_function=None,
                 estimate_cd: bool = False, area_scale=None):
        """``area_scale``: optional (times, factors) table multiplying the drag area, linear in time
        (e.g. an attitude that follows the formation's pitch); unlike ``area_function`` the compiled
        force path supports it."""
        super().__init__()
        self.atmosphere = atmosphere
        self.area_scale = None if area_scale is None else (np.asarray(area_scale[0], float),
                                                           np.asarray(area_scale[1], float))
        self.sc = spacecraft
        self.cd = Parameter("drag.Cd", cd, scale=0.1, estimated=estimate_cd, minimum=0.0)
        self.parameters = [self.cd]
        self.area_function = area_function

    def _density(self, env, r=None):
        r = env.r if r is None else r
        ri = env.rot @ r
        sun = env.sun if self.atmosphere.needs_sun else None
        return self.atmosphere.density(env.t, ri, sun, r)

    def _vrel(self, env, r, v):
        w = env.model.rotation.omega * env.rot[2]          # Earth's spin axis in GCRF
        return v - np.cross(w, r), w

    def _k(self, env):
        area = self.area_function(env) if self.area_function is not None else self.sc.drag_area
        if self.area_scale is not None:
            area = area * float(np.interp(env.t, *self.area_scale))
        return 0.5 * self.cd.value * area / env.mass

    def acceleration(self, env):
        rho = self._density(env)
        if rho == 0.0:
            return np.zeros(3)
        vr, _ = self._vrel(env, env.r, env.v)
        return -self._k(env) * rho * math.sqrt(vr @ vr) * vr

    def partials(self, env):
        rho = self._density(env)
        if rho == 0.0:
            z = np.zeros((3, 3))
            return np.zeros(3), z, z, np.zeros((3, 1))
        vr, w = self._vrel(env, env.r, env.v)
        vn = math.sqrt(vr @ vr)
        k = self._k(env)
        a = -k * rho * vn * vr
        dv = -k * rho * (vn * np.eye(3) + np.outer(vr, vr) / vn)
        wx = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        h = 50.0
        grad = np.empty(3)
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            grad[i] = (self._density(env, env.r + e) - self._density(env, env.r - e)) / (2 * h)
        dr = -dv @ wx + np.outer(-k * vn * vr, grad)
        dp = (a / self.cd.value)[:, None] if self.cd.value != 0 else np.zeros((3, 1))
        return a, dr, dv, dp


# ============================================================================ SRP


def shadow_geometry(r, sun, r_earth=6378137.0):
    """(a, b, c): apparent radii of Sun and Earth and their separation, seen from r [rad]."""
    d = sun - r
    dn = math.sqrt(d @ d)
    rn = math.sqrt(r @ r)
    a = math.asin(min(R_SUN / dn, 1.0))
    b = math.asin(min(r_earth / rn, 1.0))
    c = math.acos(max(-1.0, min(1.0, -(r @ d) / (rn * dn))))
    return a, b, c


def shadow_function(r, sun, r_earth=6378137.0):
    """Fraction of the solar disc visible (conical model with penumbra): 1 sunlit, 0 umbra."""
    a, b, c = shadow_geometry(r, sun, r_earth)
    if c >= a + b:
        return 1.0
    if c <= b - a:
        return 0.0
    if c <= a - b:                       # annular (Earth inside the Sun's disc): not for LEO, kept for completeness
        return 1.0 - (b * b) / (a * a)
    x = (c * c + a * a - b * b) / (2 * c)
    y = math.sqrt(max(a * a - x * x, 0.0))
    area = a * a * math.acos(max(-1.0, min(1.0, x / a))) + b * b * math.acos(max(-1.0, min(1.0, (c - x) / b))) - c * y
    return 1.0 - area / (math.pi * a * a)


class SolarRadiationPressure(ForceComponent):
    """Cannonball SRP, a = nu Cr P0 (AU/d)^2 A/m e_(sun->sat), conical shadow; Cr is a parameter."""
    name = "srp"

    def __init__(self, spacecraft: Spacecraft, cr: float = 1.3, shadow: bool = True, estimate_cr: bool = False,
                 r_earth: float = 6378137.0):
        super().__init__()
        self.sc = spacecraft
        self.cr = Parameter("srp.Cr", cr, scale=0.1, estimated=estimate_cr, minimum=0.0)
        self.parameters = [self.cr]
        self.shadow = shadow
        self.r_earth = r_earth

    def _core(self, env):
        d = env.r - env.sun
        dn = math.sqrt(d @ d)
        nu = shadow_function(env.r, env.sun, self.r_earth) if self.shadow else 1.0
        f = nu * SOLAR_PRESSURE_1AU * AU * AU * self.sc.srp_area / env.mass
        return d, dn, f

    def acceleration(self, env):
        d, dn, f = self._core(env)
        return self.cr.value * f * d / dn ** 3

    def partials(self, env):
        d, dn, f = self._core(env)
        a = self.cr.value * f * d / dn ** 3
        dr = self.cr.value * f / dn ** 3 * (np.eye(3) - 3.0 * np.outer(d, d) / dn ** 2)
        dp = (f * d / dn ** 3)[:, None]
        return a, dr, np.zeros((3, 3)), dp

    def events(self):
        if not self.shadow:
            return []
        re = self.r_earth

        def penumbra(t, r, v, env):
            a, b, c = shadow_geometry(r, env.sun, re)
            return c - (a + b)

        def umbra(t, r, v, env):
            a, b, c = shadow_geometry(r, env.sun, re)
            return c - (b - a)
        return [penumbra, umbra]


# ============================================================================ empirical


class EmpiricalAcceleration(ForceComponent):
    """RTN empirical accelerations, piecewise constant over intervals.

    ``intervals``: list of (t_start, t_end) [s past the epoch]; per interval
    three constant terms (R, T, N) and, with ``harmonic=True``, once-per-
    revolution cos u / sin u terms per axis (u = argument of latitude).
    Parameter names: ``emp[k].R``, ``emp[k].T``, ``emp[k].N``, ``emp[k].Rc`` ...
    """
    name = "empirical"

    def __init__(self, intervals, harmonic: bool = False, sigma: float = 1e-8, estimated: bool = False, prefix="emp"):
        super().__init__()
        self.intervals = [(float(a), float(b)) for a, b in intervals]
        for (a, b), (c, d) in zip(self.intervals, self.intervals[1:]):
            if c < b:
                raise ValueError("empirical acceleration intervals overlap")
        self.harmonic = harmonic
        terms = ["R", "T", "N"] + (["Rc", "Tc", "Nc", "Rs", "Ts", "Ns"] if harmonic else [])
        self.nterms = len(terms)
        for k in range(len(self.intervals)):
            for tn in terms:
                self.parameters.append(Parameter(f"{prefix}[{k}].{tn}", 0.0, scale=1e-9, sigma=sigma, estimated=estimated))

    def _interval(self, t):
        """Index of the interval containing t (``t`` should be ``env.t_switch``), or -1."""
        for k, (a, b) in enumerate(self.intervals):
            if a <= t < b:
                return k
        return -1

    def _basis(self, env):
        """(3, nterms) matrix mapping the active interval's terms to a GCRF acceleration."""
        m = rtn_matrix(env.r, env.v)           # rows R, T, N
        B = np.empty((3, self.nterms))
        B[:, :3] = m.T
        if self.harmonic:
            # argument of latitude from the node direction: u = atan2(r.z / sin i ..) via RTN of z-axis
            rz = env.r / math.sqrt(env.r @ env.r)
            n = m[2]
            node = np.cross(np.array([0.0, 0.0, 1.0]), n)
            nn = math.sqrt(node @ node)
            if nn < 1e-12:
                node = np.array([1.0, 0.0, 0.0])
            else:
                node /= nn
            cu = rz @ node
            su = rz @ np.cross(n, node)
            B[:, 3:6] = m.T * cu
            B[:, 6:9] = m.T * su
        return B

    def acceleration(self, env):
        k = self._interval(env.t_switch)
        if k < 0:
            return np.zeros(3)
        vals = np.array([p.value for p in self.parameters[k * self.nterms:(k + 1) * self.nterms]])
        if not np.any(vals):
            return np.zeros(3)
        return self._basis(env) @ vals

    def partials(self, env):
        k = self._interval(env.t_switch)
        dp = np.zeros((3, len(self.parameters)))
        if k < 0:
            z = np.zeros((3, 3))
            return np.zeros(3), z, z, dp
        B = self._basis(env)
        vals = np.array([p.value for p in self.parameters[k * self.nterms:(k + 1) * self.nterms]])
        dp[:, k * self.nterms:(k + 1) * self.nterms] = B
        a = B @ vals
        if np.any(vals):
            # the RTN axes depend on r and v: small, central differences
            dr = np.empty((3, 3))
            dv = np.empty((3, 3))
            for i in range(3):
                e = np.zeros(3)
                e[i] = 10.0
                dr[:, i] = (self._basis(env.replaced(r=env.r + e)) @ vals - self._basis(env.replaced(r=env.r - e)) @ vals) / 20.0
                e[i] = 0.01
                dv[:, i] = (self._basis(env.replaced(v=env.v + e)) @ vals - self._basis(env.replaced(v=env.v - e)) @ vals) / 0.02
        else:
            dr = np.zeros((3, 3))
            dv = np.zeros((3, 3))
        return a, dr, dv, dp

    def switch_times(self):
        out = []
        for a, b in self.intervals:
            out += [a, b]
        return out


# ============================================================================ finite burns


class FiniteBurn(ForceComponent):
    """A finite burn over [t_start, t_end] (seconds past the epoch).

    ``mode="dv"``: constant acceleration dv/duration along ``dv`` (3 components
    in ``frame`` "RTN" or "GCRF"), the dv components are parameters
    ``<name>.dv0..2``; ``mode="dv_along"``: one parameter ``<name>.dv``, the dv
    magnitude along the planned unit ``direction``; ``mode="thrust"``: thrust ``thrust`` [N] along the unit
    ``direction`` in ``frame``, a = F/m(t), thrust level a parameter
    ``<name>.F``, mass flow F/(Isp g0) when ``isp`` is given.
    """

    def __init__(self, t_start: float, t_end: float, *, spacecraft: Spacecraft | None = None, mode: str = "dv",
                 dv=(0.0, 0.0, 0.0), thrust: float = 0.0, direction=(0.0, 1.0, 0.0), frame: str = "RTN",
                 isp: float | None = None, name: str = "burn", estimated: bool = False):
        super().__init__()
        if not t_end > t_start:
            raise ValueError(f"burn {name}: end {t_end} must be after start {t_start}")
        self.t0, self.t1 = float(t_start), float(t_end)
        self.mode = mode.lower()
        self.frame = frame.upper()
        if self.frame not in ("RTN", "GCRF"):
            raise ValueError(f"burn {name}: frame must be RTN or GCRF")
        self.name = name
        self.sc = spacecraft
        self.isp = isp
        if self.mode == "dv":
            self.parameters = [Parameter(f"{name}.dv{i}", dv[i], scale=1e-3, estimated=estimated) for i in range(3)]
        elif self.mode == "dv_along":
            d = np.asarray(direction, float)
            self.direction = d / np.linalg.norm(d)
            mag = float(np.linalg.norm(dv)) if np.any(dv) else 0.0
            self.parameters = [Parameter(f"{name}.dv", mag, scale=1e-3, estimated=estimated)]
        elif self.mode == "thrust":
            d = np.asarray(direction, float)
            self.direction = d / np.linalg.norm(d)
            self.parameters = [Parameter(f"{name}.F", thrust, scale=1e-3, estimated=estimated)]
            if spacecraft is None:
                raise ValueError(f"burn {name}: thrust mode needs the spacecraft (mass)")
        else:
            raise ValueError(f"burn {name}: mode must be 'dv', 'dv_along' or 'thrust'")
        if spacecraft is not None:
            spacecraft.burns.append(self)

    @property
    def duration(self):
        return self.t1 - self.t0

    def mass_used(self, t):
        if self.mode != "thrust" or self.isp is None or t <= self.t0:
            return 0.0
        return self.parameters[0].value / (self.isp * G0) * (min(t, self.t1) - self.t0)

    def _axes(self, env):
        return rtn_matrix(env.r, env.v).T if self.frame == "RTN" else np.eye(3)

    @property
    def impulsive(self):
        """True for the dv modes: a constant acceleration, independent of the mass."""
        return self.mode in ("dv", "dv_along")

    def _vector(self):
        if self.mode == "dv":
            return np.array([p.value for p in self.parameters]) / self.duration
        if self.mode == "dv_along":
            return self.direction * self.parameters[0].value / self.duration
        return self.direction * self.parameters[0].value

    def active(self, t):
        return self.t0 <= t < self.t1

    def acceleration(self, env):
        if not self.active(env.t_switch):
            return np.zeros(3)
        a = self._axes(env) @ self._vector()
        return a if self.impulsive else a / env.mass

    def partials(self, env):
        n = len(self.parameters)
        if not self.active(env.t_switch):
            z = np.zeros((3, 3))
            return np.zeros(3), z, z, np.zeros((3, n))
        ax = self._axes(env)
        vec = self._vector()
        scale = 1.0 if self.impulsive else 1.0 / env.mass
        a = scale * ax @ vec
        if self.mode == "dv":
            dp = ax / self.duration
        elif self.mode == "dv_along":
            dp = (ax @ self.direction / self.duration)[:, None]
        else:
            # a = F / m(t) with m(t) = m0 - F (t - t0) / (Isp g0): d a / d F = dir / m (1 + F k / m)
            k = (min(env.t, self.t1) - self.t0) / (self.isp * G0) if self.isp is not None else 0.0
            dp = (scale * ax @ self.direction * (1.0 + self.parameters[0].value * k * scale))[:, None]
        dr = np.zeros((3, 3))
        dv = np.zeros((3, 3))
        if self.frame == "RTN":
            for i in range(3):
                e = np.zeros(3)
                e[i] = 10.0
                dr[:, i] = scale * (self._axes(env.replaced(r=env.r + e)) - self._axes(env.replaced(r=env.r - e))) @ vec / 20.0
                e[i] = 0.01
                dv[:, i] = scale * (self._axes(env.replaced(v=env.v + e)) - self._axes(env.replaced(v=env.v - e))) @ vec / 0.02
        return a, dr, dv, dp

    def switch_times(self):
        return [self.t0, self.t1]


# ============================================================================ the model


class ForceModel:
    """Sum of components, with the shared rotation, ephemeris and spacecraft.

    ``acceleration(t, r, v)``; ``partials(t, r, v)`` -> (a, A_r, A_v, A_p) for
    the *estimated* parameters (in ``self.estimated_parameters()`` order).
    """

    def __init__(self, components, rotation: EarthRotation, ephemeris=None, spacecraft: Spacecraft | None = None,
                 min_radius: float = 6356752.0):
        self.components = list(components)
        self.rotation = rotation
        self.ephemeris = ephemeris
        self.spacecraft = spacecraft
        self.min_radius = min_radius
        self.evaluations = 0
        self.segment = None          # (a, b) set by the propagator: the interval between switch times
        needs_eph = any(isinstance(c, (ThirdBody, SolarRadiationPressure)) or
                        (isinstance(c, Drag) and c.atmosphere.needs_sun) for c in self.components)
        if needs_eph and ephemeris is None:
            raise ValueError("this force model needs an ephemeris (Sun/Moon)")

    @property
    def epoch(self):
        return self.rotation.epoch

    def parameters(self):
        out = []
        for c in self.components:
            out += c.parameters
        return out

    def estimated_parameters(self):
        return [p for p in self.parameters() if p.estimated]

    def _check(self, t, r, v):
        rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        if not (math.isfinite(rn) and math.isfinite(v @ v)):
            raise ReentryError(f"non-finite state at t = {t:.3f} s: r = {r}, v = {v}")
        if rn < self.min_radius:
            raise ReentryError(f"satellite below the Earth's surface at t = {t:.3f} s (r = {rn / 1e3:.1f} km): re-entry")

    def acceleration(self, t, r, v):
        self.evaluations += 1
        self._check(t, r, v)
        env = Environment(self, t, r, v)
        a = self.components[0].acceleration(env)
        for c in self.components[1:]:
            a = a + c.acceleration(env)
        return a

    def partials(self, t, r, v):
        self.evaluations += 1
        self._check(t, r, v)
        env = Environment(self, t, r, v)
        a = np.zeros(3)
        Ar = np.zeros((3, 3))
        Av = np.zeros((3, 3))
        cols = []
        for c in self.components:
            ac, dr, dv, dp = c.partials(env)
            a += ac
            Ar += dr
            Av += dv
            for k, p in enumerate(c.parameters):
                if p.estimated:
                    cols.append(dp[:, k])
        Ap = np.stack(cols, axis=1) if cols else np.zeros((3, 0))
        return a, Ar, Av, Ap

    def switch_clock(self, t):
        """``t`` nudged inside the current segment, so that a step's end-point stages see the
        dynamics of the segment being integrated (a burn ending at b is still on at t = b)."""
        seg = self.segment
        if seg is None:
            return t
        lo, hi = (seg[0], seg[1]) if seg[0] <= seg[1] else (seg[1], seg[0])
        eps = 1e-9 * max(1.0, abs(hi))
        if t <= lo:
            return lo + eps
        if t >= hi:
            return hi - eps
        return t

    def switch_times(self):
        ts = set()
        for c in self.components:
            ts.update(c.switch_times())
        return sorted(ts)

    def events(self):
        out = []
        for c in self.components:
            out += c.events()
        return out

    def environment(self, t, r, v):
        return Environment(self, t, r, v)

    def prepare(self, t0: float, t1: float):
        """The compiled evaluator (:class:`models.fastforce.FastForces`) for the span [t0, t1]."""
        from .fastforce import FastForces
        return FastForces(self, t0, t1)
