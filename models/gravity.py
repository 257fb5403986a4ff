"""Spherical-harmonic gravity fields: ICGEM loader, acceleration, gradient, coefficient partials.

Formulation
-----------
Pines' singularity-free form (GRM study eq. 2.5) with direction cosines
s, t, u = x/r, y/r, z/r.  With fully normalised coefficients Cbar, Sbar and
normalised derived Legendre functions Abar_nm(u) = Pbar_nm / cos^m(phi),

    g = (a1, a2, a3) + a4 (s, t, u),
    a1 = 1/r sum rho_n m Abar_nm (C r_{m-1} + S i_{m-1})
    a2 = 1/r sum rho_n m Abar_nm (S r_{m-1} - C i_{m-1})
    a3 = 1/r sum rho_n q1 Abar_{n,m+1} (C r_m + S i_m)
    a4 = -1/r sum rho_n q2 Abar_{n+1,m+1} (C r_m + S i_m)

where rho_n = mu/r (R/r)^n, r_m + j i_m = (s + j t)^m and q1, q2 are ratios
of normalisation factors.  The gradient (Hessian of the potential) is
H = [a_ij] + b e^T + e b^T + a44 e e^T + (a4/r) I from the same functions,
with higher shifts of the Legendre index.

The fast kernels run the recursion column by column (fixed j) on the product
rho_n * Abar_{n,j} * cos^{j-1}(phi) (cos^{j-2} for the gradient), so nothing
overflows at high degree (the plain derived Legendre functions reach 1e450 near
the poles at degree 2190) and the poles are regular.  Sectorial seeds carry a
scale of 1e280 that keeps them from underflowing at high order.

:func:`acceleration_reference` is a slow, readable evaluation of the equations
above in numpy (plain Abar_nm and (s+jt)^m); the compiled kernels are tested
against it and against an extended-precision Cunningham evaluation.

>>> f = GravityField.from_icgem(DATA_DIR / "gravity" / "GGM05S.gfc", degree=20)
>>> a = f.acceleration([6878137.0, 0.0, 0.0])
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import DATA_DIR
from .gravity_kernels import (SCALE, accel_grad_many, accel_many, accel_point, build_tables, field_acceleration,
                              field_acceleration_and_gradient)
from .gravity_partials import coefficient_codes, coefficient_partials_at
from .gravity_reference import acceleration_reference, derived_legendre, potential_reference
from .icgem import MAX_DEGREE, ICGEMError, parse_icgem

__all__ = ["GravityField", "ICGEMError", "load_field", "kaula_extend", "field_acceleration",
           "field_acceleration_and_gradient", "coefficient_partials_at", "coefficient_codes", "acceleration_reference",
           "potential_reference", "derived_legendre", "MAX_DEGREE", "SCALE"]


# ============================================================================ public class


@dataclass
class GravityField:
    """A truncated spherical-harmonic field with fully normalised coefficients.

    Attributes: ``gm``, ``radius``, ``C``, ``S`` ((N+1,N+1) arrays), ``degree``,
    ``order``, ``name``, ``tide_system`` and ``synthetic_from`` (first synthetic
    degree, or None when every coefficient is real).
    """
    gm: float
    radius: float
    C: np.ndarray
    S: np.ndarray
    degree: int
    order: int
    name: str = "field"
    tide_system: str = "unknown"
    synthetic_from: int | None = None
    _tables: tuple = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------ construction
    @classmethod
    def from_icgem(cls, path, degree: int | None = None, order: int | None = None, *,
                   synthetic: bool = False, seed: int = 1, epoch_year: float | None = None,
                   zero_fill: bool = False) -> "GravityField":
        """Load an ICGEM ``.gfc`` file, truncated to ``degree`` x ``order``.

        A degree above the file's maximum is an error unless ``synthetic=True``,
        which extends the field with seeded Kaula-rule coefficients
        (rms 1e-5/n^2 per coefficient) and labels it so in ``name``.
        A bare file name is looked up in the shipped ``data/gravity`` folder.  Coefficients missing
        from the file are an error unless ``zero_fill=True``.
        """
        for label, v in (("degree", degree), ("order", order)):
            if v is not None and (isinstance(v, bool) or not float(v).is_integer() or v < 0):
                raise ValueError(f"gravity field {label} must be a non-negative integer, got {v!r}")
        p = Path(path)
        if not p.exists() and (DATA_DIR / "gravity" / p.name).exists():
            p = DATA_DIR / "gravity" / p.name
        if not p.exists():
            raise FileNotFoundError(f"gravity field file not found: {path}")
        raw = parse_icgem(p, epoch_year, zero_fill)
        gm = float(raw.header["earth_gravity_constant"].replace("D", "E"))
        radius = float(raw.header["radius"].replace("D", "E"))
        name = raw.header.get("modelname", p.stem)
        N = raw.nmax if degree is None else int(degree)
        M = N if order is None else int(order)
        if M > N or N < 0 or M < 0:
            raise ValueError(f"order {M} must be within 0..degree {N}")
        C, S = raw.C, raw.S
        synth_from = None
        if N > raw.nmax:
            if not synthetic:
                raise ValueError(f"{p.name}: degree {N} requested but the field ends at {raw.nmax}; "
                                 f"pass synthetic=True to extend it with Kaula-rule coefficients")
            C, S = kaula_extend(C, S, N, seed=seed)
            synth_from = raw.nmax + 1
            name = f"{name}+Kaula[{raw.nmax + 1}..{N}, seed {seed}] (synthetic)"
        return cls(gm, radius, C[:N + 1, :N + 1].copy(), S[:N + 1, :N + 1].copy(), N, M, name,
                   raw.header.get("tide_system", "unknown"), synth_from)

    def truncated(self, degree: int, order: int | None = None) -> "GravityField":
        order = degree if order is None else order
        if degree > self.degree or order > min(degree, self.order):
            raise ValueError(f"cannot truncate a {self.degree}x{self.order} field to {degree}x{order}")
        return GravityField(self.gm, self.radius, self.C[:degree + 1, :degree + 1].copy(),
                            self.S[:degree + 1, :degree + 1].copy(), degree, order, self.name,
                            self.tide_system, self.synthetic_from if self.synthetic_from and self.synthetic_from <= degree else None)

    def with_constants(self, gm: float, radius: float, rescale: bool = False) -> "GravityField":
        """Copy with another GM and reference radius.

        ``rescale=True`` rescales the coefficients so that the potential is unchanged
        (C' = C (GM/GM') (R/R')^n); ``rescale=False`` keeps the coefficients, which is
        what a study that states its own constants (the GRM study's Table 2.4) means.
        """
        C, S = self.C.copy(), self.S.copy()
        if rescale:
            n = np.arange(self.degree + 1)[:, None]
            f = (self.gm / gm) * (self.radius / radius) ** n
            C *= f
            S *= f
        return GravityField(gm, radius, C, S, self.degree, self.order, f"{self.name} (GM {gm:.9e}, R {radius:.1f})",
                            self.tide_system, self.synthetic_from)

    def with_coefficients(self, updates: dict) -> "GravityField":
        """Copy with {('C'|'S', n, m): value} replaced (used by estimators)."""
        C, S = self.C.copy(), self.S.copy()
        for (kind, n, m), v in updates.items():
            (C if kind.upper() == "C" else S)[n, m] = v
        return GravityField(self.gm, self.radius, C, S, self.degree, self.order, self.name,
                            self.tide_system, self.synthetic_from)

    @property
    def tables(self):
        if self._tables is None:
            self._tables = build_tables(self.C, self.S, self.degree, self.order)
        return self._tables

    # ------------------------------------------------------------ evaluation
    def acceleration(self, r_itrf):
        """Acceleration [m/s^2] (central term included) at (3,) or (N,3) ITRF positions."""
        if type(r_itrf) is np.ndarray and r_itrf.shape == (3,) and r_itrf.dtype == np.float64:
            # one point: straight into the compiled kernel, which checks the position itself
            t = self.tables
            out = np.empty(3)
            if not accel_point(r_itrf, self.gm, self.radius, self.degree, self.order, t[0], t[1], t[2], out):
                _check_positions(r_itrf[None, :], self.radius)
            return out
        pos = np.ascontiguousarray(np.atleast_2d(np.asarray(r_itrf, dtype=float)))
        _check_positions(pos, self.radius)
        out = np.empty_like(pos)
        off, rec, ca, _ = self.tables
        accel_many(pos, self.gm, self.radius, self.degree, self.order, off, rec, ca, out)
        return out[0] if np.ndim(r_itrf) == 1 else out

    def acceleration_and_gradient(self, r_itrf):
        """(acceleration, gradient d a / d r) at (3,) or (N,3) ITRF positions."""
        pos = np.ascontiguousarray(np.atleast_2d(np.asarray(r_itrf, dtype=float)))
        _check_positions(pos, self.radius)
        out = np.empty_like(pos)
        hess = np.empty((pos.shape[0], 3, 3))
        off, rec, ca, cg = self.tables
        accel_grad_many(pos, self.gm, self.radius, self.degree, self.order, off, rec, ca, cg, out, hess)
        if np.ndim(r_itrf) == 1:
            return out[0], hess[0]
        return out, hess

    def gradient(self, r_itrf):
        """Gravity gradient tensor d a / d r [1/s^2], (3,3) or (N,3,3)."""
        return self.acceleration_and_gradient(r_itrf)[1]

    def coefficient_partials(self, r_itrf, coefficients):
        """d acceleration / d coefficient for [('C'|'S', n, m), ...]: (3,k) or (N,3,k).

        The acceleration is linear in the coefficients, so each column is the
        acceleration of a field holding only that coefficient, set to one.
        """
        pos = np.atleast_2d(np.asarray(r_itrf, float))
        cols = []
        for kind, n, m in coefficients:
            if n > self.degree or m > min(n, self.order):
                raise ValueError(f"coefficient {kind}{n},{m} is outside the {self.degree}x{self.order} field")
            unit = _unit_field(self.gm, self.radius, kind.upper(), n, m)
            cols.append(unit.acceleration(pos))
        res = np.stack(cols, axis=-1) if cols else np.zeros(pos.shape + (0,))
        return res[0] if np.ndim(r_itrf) == 1 else res

    def __str__(self):
        return f"{self.name} {self.degree}x{self.order}"


_UNIT_CACHE: dict = {}


def _unit_field(gm, radius, kind, n, m):
    key = (gm, radius, kind, n, m)
    f = _UNIT_CACHE.get(key)
    if f is None:
        C = np.zeros((n + 1, n + 1))
        S = np.zeros((n + 1, n + 1))
        (C if kind == "C" else S)[n, m] = 1.0
        f = GravityField(gm, radius, C, S, n, m, f"unit {kind}{n},{m}")
        _UNIT_CACHE[key] = f
    return f


def _check_positions(pos, radius):
    if not np.all(np.isfinite(pos)):
        raise ValueError("gravity: non-finite position")
    rr = np.sqrt(np.sum(pos * pos, axis=1))
    if np.any(rr < 0.5 * radius):
        raise ValueError(f"gravity: position at r = {rr.min():.1f} m is deep inside the Earth")


def kaula_extend(C, S, degree, seed=1, amplitude=1e-5):
    """Extend coefficient arrays to ``degree`` with N(0, (amplitude/n^2)^2) coefficients (seeded)."""
    n0 = C.shape[0] - 1
    rng = np.random.default_rng(seed)
    C2 = np.zeros((degree + 1, degree + 1))
    S2 = np.zeros((degree + 1, degree + 1))
    C2[:n0 + 1, :n0 + 1] = C
    S2[:n0 + 1, :n0 + 1] = S
    for n in range(n0 + 1, degree + 1):
        sig = amplitude / n ** 2
        C2[n, :n + 1] = rng.normal(0.0, sig, n + 1)
        S2[n, 1:n + 1] = rng.normal(0.0, sig, n)
    return C2, S2


def load_field(spec: str | os.PathLike = "GGM05S", degree=None, order=None, **kw) -> GravityField:
    """Convenience: a shipped model by name (GGM05S, EGM2008_120, JGM3) or a path."""
    p = Path(spec)
    if p.suffix != ".gfc":
        p = DATA_DIR / "gravity" / f"{spec}.gfc"
    return GravityField.from_icgem(p, degree, order, **kw)
