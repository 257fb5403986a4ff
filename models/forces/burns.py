"""Finite burns over [t_start, t_end] (seconds past the epoch).

Modes:

* ``"dv"``: constant acceleration dv / duration along the three components of
  ``dv`` in ``frame`` ("RTN" or "GCRF"); parameters ``<name>.dv0..2`` [m/s];
* ``"dv_along"``: one parameter ``<name>.dv``, the dv magnitude along the planned
  unit ``direction``;
* ``"thrust"``: thrust ``<name>.F`` [N] along ``direction``, a = F / m(t), with
  the mass flow F / (Isp g0) when ``isp`` is given (the spacecraft's mass follows).

In the RTN frame the axes depend on the state; their part of the partials is a
central difference (10 m, 1 cm/s).

>>> from models.forces import FiniteBurn
>>> b = FiniteBurn(3600.0, 3664.3, mode="dv", dv=(0.0, 0.0114, 0.0), name="trim")
>>> [p.name for p in b.parameters]
['trim.dv0', 'trim.dv1', 'trim.dv2']
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.constants import G0
from models.frames import rtn_rows
from models.parameters import Parameter

from .base import CompiledComponent, Spacecraft

__all__ = ["FiniteBurn", "burn_term", "KIND"]

KIND = 6
_MODES = ("dv", "dv_along", "thrust")


@kernel_jit
def _burn_vector(r, v, par, mass, out):
    """The burn's GCRF acceleration at (r, v) into ``out`` (the record layout of :func:`burn_term`)."""
    mode, frame = int(par[2]), int(par[3])
    if mode == 0:
        dur = par[1] - par[0]
        x, y, z = par[4] / dur, par[5] / dur, par[6] / dur
    elif mode == 1:
        s = par[7] / (par[1] - par[0])
        x, y, z = par[4] * s, par[5] * s, par[6] * s
    else:
        s = par[7] / mass
        x, y, z = par[4] * s, par[5] * s, par[6] * s
    if frame == 0:
        R = np.empty((3, 3))
        rtn_rows(r, v, R)
        for i in range(3):
            out[i] = R[0, i] * x + R[1, i] * y + R[2, i] * z
    else:
        out[0], out[1], out[2] = x, y, z


@kernel_jit
def burn_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """Record ``par = (t0, t1, mode, frame, c0, c1, c2, value, 1 / (Isp g0))``: mode 0 "dv" (c: the dv
    components), 1 "dv_along" and 2 "thrust" (c: the unit direction, value: dv or F); frame 0 RTN, 1 GCRF."""
    t0, t1 = par[0], par[1]
    if not (t0 <= t_sw < t1):
        return
    mode, frame = int(par[2]), int(par[3])
    acc = np.empty(3)
    _burn_vector(r, v, par, mass, acc)
    for i in range(3):
        a[i] += acc[i]
    # parameter columns: the axes (times the mass factor of a thrust whose fuel use lowers the mass)
    R = np.empty((3, 3))
    if frame == 0:
        rtn_rows(r, v, R)
    else:
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
    dur = t1 - t0
    if mode == 0:
        for i in range(3):
            for j in range(3):
                dp[i, j] = R[j, i] / dur
    else:
        if mode == 1:
            f = 1.0 / dur
        else:
            # a = F / m(t), m(t) = m0 - F (t - t0) / (Isp g0): d a / d F = dir / m (1 + F k / m)
            k = (min(t, t1) - t0) * par[8]
            f = (1.0 + par[7] * k / mass) / mass
        for i in range(3):
            dp[i, 0] = f * (R[0, i] * par[4] + R[1, i] * par[5] + R[2, i] * par[6])
    if want and frame == 0:
        ap = np.empty(3)
        am = np.empty(3)
        x = np.empty(3)
        for j in range(6):
            h = 10.0 if j < 3 else 0.01
            for i in range(3):
                x[i] = r[i] if j < 3 else v[i]
            x[j % 3] += h
            if j < 3:
                _burn_vector(x, v, par, mass, ap)
            else:
                _burn_vector(r, x, par, mass, ap)
            x[j % 3] -= 2 * h
            if j < 3:
                _burn_vector(x, v, par, mass, am)
            else:
                _burn_vector(r, x, par, mass, am)
            for i in range(3):
                if j < 3:
                    Ar[i, j] += (ap[i] - am[i]) / (2 * h)
                else:
                    Av[i, j - 3] += (ap[i] - am[i]) / (2 * h)


class FiniteBurn(CompiledComponent):
    """A finite burn; see the module docstring for the modes and their parameters."""
    kind = KIND
    term = staticmethod(burn_term)
    uses_mass = True

    def __init__(self, t_start: float, t_end: float, *, spacecraft: Spacecraft | None = None, mode: str = "dv",
                 dv=(0.0, 0.0, 0.0), thrust: float = 0.0, direction=(0.0, 1.0, 0.0), frame: str = "RTN",
                 isp: float | None = None, name: str = "burn", estimated: bool = False, sigma: float = math.inf):
        super().__init__()
        if not sigma > 0:
            raise ValueError(f"burn {name}: the a-priori sigma must be > 0 (inf: none), got {sigma!r}")
        if not (math.isfinite(t_start) and math.isfinite(t_end) and t_end > t_start):
            raise ValueError(f"burn {name}: end {t_end} must be after start {t_start}")
        self.t0, self.t1 = float(t_start), float(t_end)
        self.mode = mode.lower()
        self.frame = frame.upper()
        if self.frame not in ("RTN", "GCRF"):
            raise ValueError(f"burn {name}: frame must be RTN or GCRF")
        if self.mode not in _MODES:
            raise ValueError(f"burn {name}: mode must be 'dv', 'dv_along' or 'thrust'")
        if isp is not None and not (isp > 0 and math.isfinite(isp)):
            raise ValueError(f"burn {name}: isp must be positive, got {isp}")
        self.name = name
        self.sc = spacecraft
        self.isp = isp
        self.direction = None
        if not all(math.isfinite(float(x)) for x in dv):
            raise ValueError(f"burn {name}: dv must be finite, got {dv!r}")
        if self.mode == "dv":
            self.parameters = [Parameter(f"{name}.dv{i}", dv[i], scale=1e-3, sigma=sigma, estimated=estimated)
                               for i in range(3)]
        else:
            d = np.asarray(direction, float)
            if not np.linalg.norm(d) > 0:
                raise ValueError(f"burn {name}: the direction must not be zero")
            self.direction = d / np.linalg.norm(d)
            if self.mode == "dv_along":
                mag = float(np.linalg.norm(dv)) if np.any(dv) else 0.0
                self.parameters = [Parameter(f"{name}.dv", mag, scale=1e-3, sigma=sigma, estimated=estimated)]
            else:
                if spacecraft is None:
                    raise ValueError(f"burn {name}: thrust mode needs the spacecraft (mass)")
                if not (math.isfinite(thrust) and thrust >= 0):
                    raise ValueError(f"burn {name}: thrust must be a number >= 0 (N), got {thrust!r}")
                self.parameters = [Parameter(f"{name}.F", thrust, scale=1e-3, sigma=sigma, estimated=estimated)]
        self._watch()
        if spacecraft is not None:
            spacecraft.attach(self)

    @property
    def duration(self):
        return self.t1 - self.t0

    @property
    def impulsive(self):
        """True for the dv modes: a constant acceleration, independent of the mass."""
        return self.mode in ("dv", "dv_along")

    def active(self, t):
        return self.t0 <= t < self.t1

    def mass_flow(self):
        """(start, end, kg/s) of the fuel this burn uses, or None."""
        if self.mode != "thrust" or self.isp is None:
            return None
        return (self.t0, self.t1, self.parameters[0].value / (self.isp * G0))

    @classmethod
    def examples(cls, spacecraft):
        return [cls(100.0, 400.0, spacecraft=spacecraft, mode="thrust", thrust=0.08, direction=(0.1, 1.0, 0.05),
                    isp=40.0, estimated=True, name="thrust"),
                cls(100.0, 400.0, mode="dv", dv=(0.001, 0.01, -0.002), estimated=True, name="rtn"),
                cls(100.0, 400.0, mode="dv_along", dv=(0.0, 0.004, 0.0), direction=(0.1, 1.0, 0.0), estimated=True,
                    name="along"),
                cls(100.0, 400.0, mode="dv", dv=(0.0, 0.005, 0.0), frame="GCRF", name="gcrf")]

    def _build_record(self):
        if self.mode == "dv":
            c, value = [p.value for p in self.parameters], 0.0
        else:
            c, value = list(self.direction), self.parameters[0].value
        kisp = 1.0 / (self.isp * G0) if (self.mode == "thrust" and self.isp is not None) else 0.0
        par = [self.t0, self.t1, _MODES.index(self.mode), 0 if self.frame == "RTN" else 1] + c + [value, kisp]
        return np.array(par, float), np.zeros((1, 1))

    def switch_times(self):
        return [self.t0, self.t1]
