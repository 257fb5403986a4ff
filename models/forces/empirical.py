"""Empirical accelerations in the RTN frame, piecewise constant over intervals.

Per interval three constant terms (R, T, N) and, with ``harmonic=True``,
once-per-revolution terms ``cos u`` and ``sin u`` per axis (u: argument of
latitude).  Parameter names ``emp[k].R``, ``emp[k].T``, ``emp[k].N``,
``emp[k].Rc`` ... ``emp[k].Ns``.  The RTN axes depend on the state; their part
of the partials is a central difference (10 m, 1 cm/s), being small.

>>> from models.forces import EmpiricalAcceleration
>>> emp = EmpiricalAcceleration([(0.0, 900.0), (900.0, 1800.0)])
>>> [p.name for p in emp.parameters][:4]
['emp[0].R', 'emp[0].T', 'emp[0].N', 'emp[1].R']
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.frames import rtn_rows
from models.parameters import Parameter

from .base import CompiledComponent

__all__ = ["EmpiricalAcceleration", "empirical_term", "interval_index", "KIND"]

KIND = 5
_TERMS = ("R", "T", "N", "Rc", "Tc", "Nc", "Rs", "Ts", "Ns")


@kernel_jit
def interval_index(t, starts, ends):
    """Index of the interval [starts[k], ends[k]) holding t (sorted, disjoint), or -1."""
    lo, hi = 0, starts.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if starts[mid] <= t:
            lo = mid + 1
        else:
            hi = mid
    k = lo - 1
    if k >= 0 and t < ends[k]:
        return k
    return -1


@kernel_jit
def _argument_of_latitude(R):
    """(cos u, sin u) from the RTN rows R (node = z x h)."""
    nx, ny = -R[2, 1], R[2, 0]
    nn = math.sqrt(nx * nx + ny * ny)
    if nn < 1e-12:
        nx, ny, nn = 1.0, 0.0, 1.0
    nx /= nn
    ny /= nn
    cu = R[0, 0] * nx + R[0, 1] * ny
    px = -R[2, 2] * ny                   # h x node
    py = R[2, 2] * nx
    pz = R[2, 0] * ny - R[2, 1] * nx
    su = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz
    return cu, su


@kernel_jit
def _empirical_basis(r, v, harmonic, B):
    """B (3, 9): GCRF acceleration per unit of each term (R, T, N, then cos u and sin u terms)."""
    R = np.empty((3, 3))
    rtn_rows(r, v, R)
    cu, su = _argument_of_latitude(R) if harmonic else (0.0, 0.0)
    for ax in range(3):
        for i in range(3):
            B[i, ax] = R[ax, i]
            B[i, 3 + ax] = R[ax, i] * cu
            B[i, 6 + ax] = R[ax, i] * su


@kernel_jit
def empirical_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """Record ``par = (number of intervals n, terms per interval, harmonic, values[n * terms])``,
    ``tab`` rows (start, end) of the intervals; dp: the active interval's columns."""
    nint, nt = int(par[0]), int(par[1])
    harmonic = par[2] != 0.0
    k = interval_index(t_sw, tab[:, 0], tab[:, 1])
    if k < 0:
        return
    vals = par[3 + k * nt:3 + (k + 1) * nt]
    B = np.empty((3, 9))
    _empirical_basis(r, v, harmonic, B)
    for i in range(3):
        for j in range(nt):
            dp[i, k * nt + j] = B[i, j]
            a[i] += B[i, j] * vals[j]
    if want:
        Bp = np.empty((3, 9))
        Bm = np.empty((3, 9))
        x = np.empty(3)
        for j in range(6):
            h = 10.0 if j < 3 else 0.01
            for sgn in range(2):
                step = h if sgn == 0 else -h
                for i in range(3):
                    x[i] = r[i] if j < 3 else v[i]
                x[j % 3] += step
                if j < 3:
                    _empirical_basis(x, v, harmonic, Bp if sgn == 0 else Bm)
                else:
                    _empirical_basis(r, x, harmonic, Bp if sgn == 0 else Bm)
            for i in range(3):
                d = 0.0
                for q in range(nt):
                    d += (Bp[i, q] - Bm[i, q]) * vals[q]
                if j < 3:
                    Ar[i, j] += d / (2 * h)
                else:
                    Av[i, j - 3] += d / (2 * h)


class EmpiricalAcceleration(CompiledComponent):
    """RTN empirical accelerations, piecewise constant over ``intervals`` [(t_start, t_end), ...]."""
    name = "empirical"
    kind = KIND
    term = staticmethod(empirical_term)

    def __init__(self, intervals, harmonic: bool = False, sigma: float = 1e-8, estimated: bool = False, prefix="emp"):
        super().__init__()
        self.intervals = [(float(a), float(b)) for a, b in intervals]
        for (a, b), (c, d) in zip(self.intervals, self.intervals[1:]):
            if c < b:
                raise ValueError("empirical acceleration intervals overlap")
        for a, b in self.intervals:
            if not b > a:
                raise ValueError(f"empirical acceleration interval ({a}, {b}) is empty")
        self.harmonic = harmonic
        terms = _TERMS if harmonic else _TERMS[:3]
        self.nterms = len(terms)
        for k in range(len(self.intervals)):
            for tn in terms:
                self.parameters.append(Parameter(f"{prefix}[{k}].{tn}", 0.0, scale=1e-9, sigma=sigma, estimated=estimated))
        self._table = np.array(self.intervals, float).reshape(-1, 2)
        self._watch()

    def interval(self, t):
        """Index of the interval holding t (give ``env.t_switch`` inside a propagation), or -1."""
        return int(interval_index(float(t), self._table[:, 0], self._table[:, 1]))

    @classmethod
    def examples(cls, spacecraft):
        out = []
        for harmonic in (False, True):
            emp = cls([(0.0, 300.0), (300.0, 600.0)], harmonic=harmonic, estimated=True)
            for i, p in enumerate(emp.parameters):
                p.value = 1e-8 * (i % 5 - 2)
            out.append(emp)
        return out

    def _build_record(self):
        par = np.concatenate([[len(self.intervals), self.nterms, 1.0 if self.harmonic else 0.0],
                              [p.value for p in self.parameters]])
        return par, self._table

    def switch_times(self):
        out = []
        for a, b in self.intervals:
            out += [a, b]
        return out
