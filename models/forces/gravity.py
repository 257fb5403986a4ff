"""The Earth's gravity: a spherical-harmonic field, or a point mass.

:class:`EarthGravity` evaluates a :class:`models.gravity.GravityField` in ITRF
with the field's compiled recursion (acceleration and gradient from one pass);
chosen Stokes coefficients can be estimated (the field is linear in them, so their
partials are the accelerations of unit fields).  :class:`PointMass` is the
two-body attraction (tests, Encke references).

>>> import numpy as np
>>> from models.forces import ForceModel, PointMass
>>> from models.frames import ConstantRateRotation
>>> from models.time import Epoch
>>> model = ForceModel([PointMass(3.986004415e14)], ConstantRateRotation(Epoch("2004-09-29T00:00:00"), 0.0))
>>> a = model.acceleration(0.0, np.array([7e6, 0.0, 0.0]), np.zeros(3))
>>> round(float(a[0]), 4)
-8.1347
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.gravity import GravityField, field_acceleration, field_acceleration_and_gradient
from models.parameters import Parameter

from .base import CompiledComponent

__all__ = ["EarthGravity", "PointMass", "gravity_term", "point_mass_term", "KIND_FIELD", "KIND_POINT_MASS"]

KIND_FIELD = 0
KIND_POINT_MASS = 1


@kernel_jit
def gravity_term(r, M, gm, radius, degree, order, off, rec, ca, cg, want, a, Ar):
    """Field acceleration at the GCRF position r (M: GCRF -> ITRF) added to ``a``, and its
    gradient M^T H M added to ``Ar`` when ``want``."""
    x = M[0, 0] * r[0] + M[0, 1] * r[1] + M[0, 2] * r[2]
    y = M[1, 0] * r[0] + M[1, 1] * r[1] + M[1, 2] * r[2]
    z = M[2, 0] * r[0] + M[2, 1] * r[1] + M[2, 2] * r[2]
    gi = np.empty(3)
    if want:
        H = np.empty((3, 3))
        field_acceleration_and_gradient(x, y, z, gm, radius, degree, order, off, rec, ca, cg, gi, H)
        HM = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                HM[i, j] = H[i, 0] * M[0, j] + H[i, 1] * M[1, j] + H[i, 2] * M[2, j]
        for i in range(3):
            for j in range(3):
                Ar[i, j] += M[0, i] * HM[0, j] + M[1, i] * HM[1, j] + M[2, i] * HM[2, j]
    else:
        field_acceleration(x, y, z, gm, radius, degree, order, off, rec, ca, gi)
    for i in range(3):
        a[i] += M[0, i] * gi[0] + M[1, i] * gi[1] + M[2, i] * gi[2]


@kernel_jit
def point_mass_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """a = -GM r / |r|^3; record ``par = (GM,)``."""
    gm = par[0]
    rn2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
    rn = math.sqrt(rn2)
    f = -gm / (rn2 * rn)
    for i in range(3):
        a[i] += f * r[i]
    if want:
        for i in range(3):
            for j in range(3):
                Ar[i, j] += f * ((1.0 if i == j else 0.0) - 3.0 * r[i] * r[j] / rn2)


class EarthGravity(CompiledComponent):
    """Central body plus spherical harmonics, evaluated in ITRF.

    ``estimate``: list of ('C'|'S', n, m) coefficients exposed as estimated parameters
    ``gravity.C<n>,<m>``; changing one re-tabulates the field (observed).
    """
    name = "gravity"
    kind = KIND_FIELD

    def __init__(self, field: GravityField, estimate=()):
        super().__init__()
        self.base_field = field
        self.coefficients = [(k.upper(), int(n), int(m)) for k, n, m in estimate]
        for kind, n, m in self.coefficients:
            val = (field.C if kind == "C" else field.S)[n, m]
            self.parameters.append(Parameter(f"gravity.{kind}{n},{m}", val, scale=1e-9, estimated=True))
        self._field = field
        self._watch()

    def _changed(self, p):
        super()._changed(p)
        self._field = None

    @classmethod
    def examples(cls, spacecraft):
        from models.gravity import load_field
        return [cls(load_field("GGM05S", 8), estimate=[("C", 2, 0), ("S", 3, 1)])]

    @property
    def field(self) -> GravityField:
        """The field with the current values of the estimated coefficients."""
        if self._field is None:
            self._field = self.base_field.with_coefficients(
                {c: p.value for c, p in zip(self.coefficients, self.parameters)})
        return self._field

    def _build_record(self):
        f = self.field
        return np.array([f.gm, f.radius, f.degree, f.order]), np.zeros((1, 1))

    def kernel_tables(self):
        """(off, rec, ca, cg): the field's recursion tables, handed to the kernel with the record."""
        return self.field.tables

    def _call(self, env, want):
        f = self.field
        off, rec, ca, cg = f.tables
        a = np.zeros(3)
        Ar = np.zeros((3, 3))
        gravity_term(env.r, env.rot, f.gm, f.radius, f.degree, f.order, off, rec, ca, cg, want, a, Ar)
        dp = self.coefficient_partials(env.r, env.rot) if want else np.zeros((3, len(self.parameters)))
        return a, Ar, np.zeros((3, 3)), dp

    def coefficient_partials(self, r, M):
        """d a / d (estimated coefficients), (3, k) in GCRF: unit-field accelerations (Python)."""
        if not self.coefficients:
            return np.zeros((3, 0))
        return M.T @ self.field.coefficient_partials(M @ r, self.coefficients)


class PointMass(CompiledComponent):
    """Central two-body attraction only."""
    name = "point_mass"
    kind = KIND_POINT_MASS
    term = staticmethod(point_mass_term)

    def __init__(self, gm: float):
        super().__init__()
        self.gm = float(gm)
        self._watch()

    @classmethod
    def examples(cls, spacecraft):
        return [cls(3.986004415e14)]

    def _build_record(self):
        return np.array([self.gm]), np.zeros((1, 1))
