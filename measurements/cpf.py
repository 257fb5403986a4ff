"""CPF predictions: the record ``10`` Earth-fixed positions (MJD, seconds of day) with the H1/H2 headers,
interpolated by :meth:`Cpf.position_at`."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.time import Epoch

from .ilrs_base import IlrsFormatError, number, read_lines

__all__ = ["Cpf", "read_cpf"]


@dataclass
class Cpf:
    """A CPF prediction: target, provider, and Earth-fixed positions at UTC epochs (seconds past ``epoch``)."""
    target: str
    provider: str
    ilrs_id: str
    epoch: Epoch
    t: np.ndarray
    r_itrf: np.ndarray
    step: float

    def position_at(self, t, order: int = 10) -> np.ndarray:
        """Lagrange interpolation (``order`` + 1 nodes around each time) of the positions; t in seconds
        past ``epoch`` (UTC), inside the prediction's span."""
        t = np.atleast_1d(np.asarray(t, float))
        if t.min() < self.t[0] - 1e-6 or t.max() > self.t[-1] + 1e-6:
            raise ValueError(f"CPF {self.target}: times outside the prediction ({self.t[0]:.0f} to {self.t[-1]:.0f} s)")
        n = self.t.size
        m = min(order + 1, n)
        out = np.empty((t.size, 3))
        for k, tk in enumerate(t):
            i = int(np.searchsorted(self.t, tk)) - m // 2
            i = min(max(i, 0), n - m)
            x = self.t[i:i + m]
            w = np.ones(m)
            for j in range(m):
                for q in range(m):
                    if q != j:
                        w[j] *= (tk - x[q]) / (x[j] - x[q])
            out[k] = w @ self.r_itrf[i:i + m]
        return out


def read_cpf(path) -> Cpf:
    """Record 10 positions of a CPF file (v1 or v2), with its H1/H2 headers."""
    path = Path(path)
    lines = read_lines(path)
    target = provider = ilrs = None
    rows = []
    for lineno, raw in enumerate(lines, 1):
        tok = raw.split()
        if not tok:
            continue
        rid = tok[0].lower()
        if rid == "h1":
            if len(tok) < 10 or tok[1].upper() != "CPF":
                raise IlrsFormatError(f"{path}:{lineno}: H1 must read 'H1 CPF version source yyyy mm dd hh seq target'")
            provider, target = tok[3], tok[-1]
        elif rid == "h2":
            if len(tok) < 4:
                raise IlrsFormatError(f"{path}:{lineno}: H2 has {len(tok) - 1} fields")
            ilrs = tok[1]
        elif rid == "10":
            if target is None:
                raise IlrsFormatError(f"{path}:{lineno}: position record before the H1 header")
            if len(tok) < 8:
                raise IlrsFormatError(f"{path}:{lineno}: record 10 has {len(tok) - 1} fields, expected 7")
            mjd = number(tok[2], path, lineno, "the MJD", integer=True)
            sod = number(tok[3], path, lineno, "the seconds of day")
            xyz = [number(v, path, lineno, "a position") for v in tok[5:8]]
            if not 6.4e6 < math.sqrt(sum(v * v for v in xyz)) < 5e8:
                raise IlrsFormatError(f"{path}:{lineno}: position {xyz} m is not an orbit")
            rows.append((mjd, sod, xyz, lineno))
        elif rid in ("99", "h9") or rid.startswith(("h", "20", "30", "40", "50", "60", "70")):
            continue
        else:
            raise IlrsFormatError(f"{path}:{lineno}: unknown CPF record type {tok[0]!r}")
    if not rows:
        raise IlrsFormatError(f"{path}: no CPF position records (10)")
    mjd0 = rows[0][0]
    epoch = Epoch.from_day_seconds(mjd0, 0.0, "UTC")
    t = np.array([(m - mjd0) * 86400.0 + s for m, s, _, _ in rows])
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise IlrsFormatError(f"{path}:{rows[bad[0] + 1][3]}: CPF times do not increase")
    steps = np.diff(t)
    step = float(np.median(steps)) if steps.size else 0.0
    if steps.size:
        gap = np.nonzero(steps > 1.5 * step)[0]
        if gap.size:
            k = int(gap[0])
            raise IlrsFormatError(f"{path}:{rows[k + 1][3]}: a gap of {steps[k]:.0f} s after the record of line "
                                  f"{rows[k][3]} (the prediction's step is {step:.0f} s): its positions cannot be "
                                  "interpolated across it")
    return Cpf(target, provider, ilrs or "", epoch, t, np.array([r for _, _, r, _ in rows]), step)
