"""Force components, the spacecraft, and the ForceModel that sums them.

A component implements ``acceleration(env)`` and ``partials(env)``; the latter
returns ``(a, da_dr, da_dv, da_dp)`` with ``da_dp`` of shape
(3, len(component.parameters)).  ``env`` is an :class:`Environment`: time, GCRF
state and lazily computed shared quantities (Earth rotation matrix, ITRF
position, Sun, Moon, spacecraft mass), so that the Sun or the rotation matrix
are computed once per evaluation however many forces use them.

Each standard component is a :class:`CompiledComponent`: its physics and its
partials are one compiled *term* function with the signature

    term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)

which adds its acceleration to ``a`` (and, when ``want``, its partials to
``Ar``, ``Av``) and writes the partials with respect to its own parameters into
``dp``.  ``par`` and ``tab`` are the component's *record*: a parameter vector
and a table built by ``record()``.  The component's Python methods call that
term with the environment's quantities; the compiled force kernel
(:mod:`models.propagation.kernel`) calls the very same term for every record
of a model in one compiled loop.  The interpreted version of each term
(``term.py_func``) is the readable reference; tests run both.
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.frames import EarthRotation
from models.parameters import Parameter

__all__ = ["ReentryError", "Spacecraft", "Environment", "ForceComponent", "CompiledComponent", "ForceModel",
           "mass_at"]


class ReentryError(RuntimeError):
    """The trajectory went below the Earth's surface (or became non-finite)."""


@kernel_jit
def mass_at(t, m0, flows):
    """Mass at time t: ``m0`` less the fuel of each burn (rows: start, end, mass flow [kg/s])."""
    m = m0
    for k in range(flows.shape[0]):
        if t > flows[k, 0]:
            m -= flows[k, 2] * (min(t, flows[k, 1]) - flows[k, 0])
    return m


class Spacecraft:
    """Mass and areas; mass decreases during thrust-mode burns with an Isp (:func:`mass_at`)."""

    def __init__(self, mass: float, drag_area: float = 1.0, srp_area: float | None = None, name: str = "sat"):
        if not (mass > 0 and math.isfinite(mass)):
            raise ValueError(f"spacecraft mass must be positive and finite, got {mass}")
        for label, area in (("drag area", drag_area), ("SRP area", srp_area)):
            if area is not None and not (math.isfinite(area) and area >= 0):
                raise ValueError(f"spacecraft {label} must be a number >= 0 (m^2), got {area}")
        self.mass0 = float(mass)
        self.drag_area = float(drag_area)
        self.srp_area = float(drag_area if srp_area is None else srp_area)
        self.name = name
        self.burns = []
        self._flows = None

    def attach(self, burn):
        """Count ``burn``'s fuel in the mass (its thrust level is observed)."""
        self.burns.append(burn)
        for p in burn.parameters:
            p.observe(self._changed)
        self._flows = None

    def _changed(self, _p):
        self._flows = None

    def mass_flows(self) -> np.ndarray:
        """(n, 3) rows of (start, end, mass flow) of the burns that use fuel."""
        if self._flows is None:
            rows = [b.mass_flow() for b in self.burns]
            rows = [r for r in rows if r is not None]
            self._flows = np.array(rows, float).reshape(-1, 3)
        return self._flows

    def mass(self, t: float) -> float:
        return float(mass_at(float(t), self.mass0, self.mass_flows()))


_NO_BODY = np.zeros(3)


class Environment:
    """Per-evaluation shared quantities, computed on first use."""

    __slots__ = ("t", "r", "v", "model", "_m", "_ri", "_sun", "_moon", "_mass")

    def __init__(self, model, t, r, v):
        self.t, self.r, self.v, self.model = t, r, v, model
        self._m = self._ri = self._sun = self._moon = self._mass = None

    @property
    def t_switch(self):
        """Time for on/off decisions: t nudged inside the segment being integrated."""
        return self.model.switch_clock(self.t)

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
    """Base class.  ``partials`` defaults to central differences (fine for small terms)."""
    name = "force"
    needs_ephemeris = False

    def __init__(self):
        self.parameters: list[Parameter] = []

    def acceleration(self, env: Environment) -> np.ndarray:
        raise NotImplementedError

    def partials(self, env: Environment):
        """Central differences in r (1 m), v (1 mm/s) and the parameters (1e-3 of their scale)."""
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

    def record(self, fresh=False):
        """(kind, par, tab) for the compiled kernel, or None when the component is Python only."""
        return None

    def switch_times(self) -> list[float]:
        return []

    def events(self) -> list:
        """Event functions g(t, r, v, env) whose sign changes mark discontinuities in derivatives."""
        return []


class CompiledComponent(ForceComponent):
    """A component whose physics is one compiled term (see the module docstring).

    Subclasses set ``kind`` (the kernel's registry code), ``term``, which of the Sun,
    the Moon and the mass the term reads (``uses_sun``, ``uses_moon``, ``uses_mass``),
    and implement ``_build_record() -> (par, tab)``.  The record is rebuilt only after
    one of the component's parameters changed.
    """
    kind = -1
    term = None
    uses_sun = uses_moon = uses_mass = False

    def __init__(self):
        super().__init__()
        self._record = None

    def _watch(self):
        """Observe the parameters: call at the end of a subclass's __init__."""
        for p in self.parameters:
            p.observe(self._changed)
        self._record = None

    def _changed(self, _p):
        self._record = None

    def _build_record(self):
        raise NotImplementedError

    @classmethod
    def examples(cls, spacecraft: Spacecraft) -> list:
        """Representative instances, one per mode, acting over 0-600 s with estimated parameters at
        non-trivial values: the kernel's parity tests run over these for every registered kind."""
        raise NotImplementedError(f"{cls.__name__} gives no examples")

    def record(self, fresh=False):
        """The cached record; ``fresh=True`` rebuilds it (re-reading non-parameter attributes such as
        the spacecraft's areas, as the kernel does when it is built)."""
        if self._record is None or fresh:
            par, tab = self._build_record()
            self._record = (self.kind, np.ascontiguousarray(par, float),
                            np.ascontiguousarray(np.atleast_2d(np.asarray(tab, float))))
        return self._record

    def _call(self, env, want):
        _, par, tab = self.record()
        a = np.zeros(3)
        Ar = np.zeros((3, 3))
        Av = np.zeros((3, 3))
        dp = np.zeros((3, len(self.parameters)))
        self.term(env.t, env.t_switch, env.r, env.v, env.rot, env.sun if self.uses_sun else _NO_BODY,
                  env.moon if self.uses_moon else _NO_BODY, env.mass if self.uses_mass else 1.0,
                  env.model.rotation.omega, par, tab, want, a, Ar, Av, dp)
        return a, Ar, Av, dp

    def acceleration(self, env):
        return self._call(env, False)[0]

    def partials(self, env):
        return self._call(env, True)


class ForceModel:
    """Sum of components, with the shared rotation, ephemeris and spacecraft.

    ``acceleration(t, r, v)``; ``partials(t, r, v)`` -> (a, A_r, A_v, A_p) for
    the *estimated* parameters (in ``self.estimated_parameters()`` order).  This is
    the Python path, one compiled term call per component; the propagator uses the
    compiled kernel of :mod:`models.propagation.kernel`, which calls the same terms.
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
        if ephemeris is None and any(c.needs_ephemeris for c in self.components):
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

    def component(self, cls):
        """The first component of type ``cls``, or None."""
        return next((c for c in self.components if isinstance(c, cls)), None)

    def check_state(self, t, r, v):
        """Raise :class:`ReentryError` for a non-finite state or one below the Earth's surface."""
        rn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        if not (math.isfinite(rn) and math.isfinite(v @ v)):
            raise ReentryError(f"non-finite state at t = {t:.3f} s: r = {r}, v = {v}")
        if rn < self.min_radius:
            raise ReentryError(f"satellite below the Earth's surface at t = {t:.3f} s (r = {rn / 1e3:.1f} km): re-entry")

    def acceleration(self, t, r, v):
        self.evaluations += 1
        self.check_state(t, r, v)
        env = Environment(self, t, r, v)
        a = self.components[0].acceleration(env)
        for c in self.components[1:]:
            a = a + c.acceleration(env)
        return a

    def partials(self, t, r, v):
        self.evaluations += 1
        self.check_state(t, r, v)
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
