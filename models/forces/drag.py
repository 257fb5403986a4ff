"""Atmospheric drag with a co-rotating atmosphere.

a = -1/2 Cd A/m rho |v_rel| v_rel,  v_rel = v - w x r,  w the Earth's spin vector.

The density comes from the atmosphere's compiled form when it has one (the
kernel evaluates it too), otherwise from its Python ``density`` (pymsis,
Jacchia-Roberts); the physics after the density is :func:`drag_physics` in both
cases.  The density gradient (for d a / d r) is the model's own where it has one (Harris-Priester,
gridded MSIS), else a central difference of 50 m.

>>> from models.atmosphere import HarrisPriester
>>> from models.forces import Drag, Spacecraft
>>> Drag(HarrisPriester(), Spacecraft(450.0, 1.0), cd=2.3).cd.name
'drag.Cd'
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.atmosphere import compiled as compiled_density
from models.parameters import ParameterSpec, make_parameter

from .base import CompiledComponent, Spacecraft

__all__ = ["Drag", "drag_term", "drag_physics", "KIND", "GRADIENT_STEP"]

KIND = 3
GRADIENT_STEP = 50.0      #: [m] central-difference step of the density gradient


@kernel_jit
def drag_physics(rho, grad, r, v, M, omega, cd, area, mass, want, a, Ar, Av, dp):
    """Drag for a given density ``rho`` and GCRF density gradient ``grad``; dp column: d a / d Cd."""
    if rho == 0.0:
        return
    wx, wy, wz = omega * M[2, 0], omega * M[2, 1], omega * M[2, 2]       # spin axis in GCRF
    vr0 = v[0] - (wy * r[2] - wz * r[1])
    vr1 = v[1] - (wz * r[0] - wx * r[2])
    vr2 = v[2] - (wx * r[1] - wy * r[0])
    vn = math.sqrt(vr0 * vr0 + vr1 * vr1 + vr2 * vr2)
    vr = (vr0, vr1, vr2)
    b = 0.5 * area / mass                 # a = -Cd b rho |v_rel| v_rel
    for i in range(3):
        dp[i, 0] = -b * rho * vn * vr[i]
        a[i] += cd * dp[i, 0]
    if want:
        k = cd * b
        dv = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                dv[i, j] = -k * rho * (vn * (1.0 if i == j else 0.0) + vr[i] * vr[j] / vn)
                Av[i, j] += dv[i, j]
        # d v_rel / d r = -[w x]; plus the density gradient
        wxm = ((0.0, -wz, wy), (wz, 0.0, -wx), (-wy, wx, 0.0))
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc -= dv[i, m] * wxm[m][j]
                Ar[i, j] += acc - k * vn * vr[i] * grad[j]


@kernel_jit
def drag_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """Record ``par = (Cd, area, density kind, n, density par[n], m, scale times[m], scale factors[m])``,
    ``tab`` the density table."""
    cd, area = par[0], par[1]
    dkind = int(par[2])
    nd = int(par[3])
    dpar = par[4:4 + nd]
    ns = int(par[4 + nd])
    if ns > 0:
        area = area * np.interp(t, par[5 + nd:5 + nd + ns], par[5 + nd + ns:5 + nd + 2 * ns])
    grad = np.zeros(3)
    rho = compiled_density.density_and_gradient(dkind, dpar, tab, t, M, r, sun, GRADIENT_STEP if want else 0.0,
                                                grad)
    drag_physics(rho, grad, r, v, M, omega, cd, area, mass, want, a, Ar, Av, dp)


class Drag(CompiledComponent):
    """Drag on a spacecraft of fixed area (``Cd``, ``drag.Cd``, a parameter).

    ``area_function(env) -> area`` may replace the fixed drag area (an attitude-dependent
    cross-section; Python path only).  ``area_scale``: optional (times, factors) table
    multiplying the area, linear in time (an attitude that follows the formation's pitch).
    """
    name = "drag"
    kind = KIND
    term = staticmethod(drag_term)
    uses_mass = True

    def __init__(self, atmosphere, spacecraft: Spacecraft, cd: float | ParameterSpec = 2.3, area_function=None,
                 estimate_cd: bool = False, area_scale=None):
        super().__init__()
        value = cd.value if isinstance(cd, ParameterSpec) else cd
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"drag coefficient must be a number >= 0, got {value!r}")
        self.atmosphere = atmosphere
        self.area_scale = None if area_scale is None else (np.asarray(area_scale[0], float),
                                                           np.asarray(area_scale[1], float))
        self.sc = spacecraft
        self.cd = make_parameter("drag.Cd", cd, scale=0.1, estimate=estimate_cd, minimum=0.0)
        self.parameters = [self.cd]
        self.area_function = area_function
        self.uses_sun = atmosphere.needs_sun
        self.needs_ephemeris = atmosphere.needs_sun
        self._watch()

    @property
    def compiled(self) -> bool:
        """True when the kernel can evaluate this drag (compiled density, no area function)."""
        return self.area_function is None and self.atmosphere.kernel_form() is not None

    @classmethod
    def examples(cls, spacecraft):
        from models.atmosphere import HarrisPriester
        return [cls(HarrisPriester(), spacecraft, 2.2, estimate_cd=True)]

    def _build_record(self):
        kind, dpar, dtab = self.atmosphere.kernel_form()
        st, sv = self.area_scale if self.area_scale is not None else (np.zeros(0), np.zeros(0))
        par = np.concatenate([[self.cd.value, self.sc.drag_area, kind, len(dpar)], dpar, [len(st)], st, sv])
        return par, dtab

    def record(self, fresh=False):
        return super().record(fresh) if self.compiled else None

    def _call(self, env, want):
        if self.compiled:
            return super()._call(env, want)
        # Python density (pymsis, Jacchia-Roberts, or an area function): same physics after the density
        area = self.area_function(env) if self.area_function is not None else self.sc.drag_area
        if self.area_scale is not None:
            area = area * float(np.interp(env.t, *self.area_scale))
        rho = self._density(env, env.r)
        grad = np.zeros(3)
        if want and rho != 0.0:
            for i in range(3):
                e = np.zeros(3)
                e[i] = GRADIENT_STEP
                grad[i] = (self._density(env, env.r + e) - self._density(env, env.r - e)) / (2 * GRADIENT_STEP)
        a = np.zeros(3)
        Ar = np.zeros((3, 3))
        Av = np.zeros((3, 3))
        dp = np.zeros((3, 1))
        drag_physics(rho, grad, env.r, env.v, env.rot, env.model.rotation.omega, self.cd.value, area, env.mass,
                     want, a, Ar, Av, dp)
        return a, Ar, Av, dp

    def _density(self, env, r):
        sun = env.sun if self.atmosphere.needs_sun else None
        return self.atmosphere.density(env.t, env.rot @ r, sun, r)
