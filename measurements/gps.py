"""GPS constellation: a YUMA almanac (shipped: week 431) or SP3 precise orbits; light time.

Almanac orbits are Keplerian with the almanac's node rate, evaluated in ITRF
(ICD-GPS-200 formulas) and rotated to GCRF with the scenario's Earth rotation.
The shipped almanac is re-referenced to the scenario epoch: it gives a realistic
31-satellite geometry, not the positions of the real satellites on that date.
SP3 files are interpolated in ITRF (Lagrange, 10 points) and rotated to GCRF.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from models.files import DATA_DIR, atomic_write_text, decimals
from models.frames import rotate_many
from models.constants import C_LIGHT
from models.elements import solve_kepler
from models.time import Epoch

GM_GPS = 3.986005e14
OMEGA_GPS = 7.2921151467e-5
DEFAULT_ALMANAC = DATA_DIR / "gps" / "yuma_week431.txt"


class GPSConstellation:
    """Positions of the GPS satellites in GCRF at times t (seconds past the rotation's epoch)."""

    def __init__(self, prns, rotation):
        self.prns = list(prns)
        self.rotation = rotation

    def index(self, prn: str) -> int:
        try:
            return self.prns.index(prn)
        except ValueError:
            raise ValueError(f"unknown GPS satellite {prn!r}; this constellation has {', '.join(self.prns)}") from None

    def positions_itrf(self, idx, t):
        raise NotImplementedError

    def positions(self, idx, t):
        """GCRF positions (N,3) for satellite indices idx (N,) at times t (N,)."""
        idx = np.asarray(idx)
        t = np.asarray(t, float)
        pe = self.positions_itrf(idx, t)
        return rotate_to_gcrf(self.rotation, t, pe)

    def velocities(self, idx, t, h=0.5):
        return (self.positions(idx, np.asarray(t) + h) - self.positions(idx, np.asarray(t) - h)) / (2 * h)


class ShiftedConstellation(GPSConstellation):
    """``base`` read from a later epoch: t = 0 here is ``offset`` s past the base's epoch, and
    ``rotation`` is the Earth rotation of that later epoch (a short arc inside a longer case)."""

    def __init__(self, base: GPSConstellation, offset: float, rotation):
        super().__init__(base.prns, rotation)
        self.base, self.offset = base, float(offset)

    def positions_itrf(self, idx, t):
        return self.base.positions_itrf(np.asarray(idx), np.asarray(t, float) + self.offset)



#: the light-time change [s] below which an iteration that has not met its tolerance is accepted (3 mm)
STALL_S = 1e-11


class LightTimeError(RuntimeError):
    """The light-time iteration did not converge: the orbit is too far from the ranges' geometry."""

def rotate_to_gcrf(rotation, t, r_itrf):
    """Vectorised ITRF -> GCRF using the rotation's node tables (or per-time matrices)."""
    t = np.ascontiguousarray(t, dtype=float).ravel()
    r_itrf = np.ascontiguousarray(r_itrf, dtype=float).reshape(-1, 3)
    if hasattr(rotation, "fast_tables") and t.size:
        step, k0, Q, W, U, th0, rate = rotation.fast_tables(float(np.min(t)), float(np.max(t)))
        out = np.empty_like(r_itrf)
        rotate_many(t, float(step), int(k0), np.ascontiguousarray(Q), np.ascontiguousarray(W),
                    np.ascontiguousarray(U, dtype=float), float(th0), float(rate), r_itrf, True, out)
        return out
    M = rotation.matrix(t).reshape(-1, 3, 3)
    return np.einsum("nji,nj->ni", M, r_itrf)


class AlmanacConstellation(GPSConstellation):
    def __init__(self, almanac: dict, rotation, healthy_only: bool = True):
        entries = {prn: a for prn, a in almanac.items() if not healthy_only or a["health"] == 0}
        super().__init__(sorted(entries), rotation)
        keys = ("e", "i0", "omegadot", "sqrta", "omega0", "w", "m0")
        self.el = {k: np.array([entries[p][k] for p in self.prns]) for k in keys}

    def positions_itrf(self, idx, t):
        el = {k: v[idx] for k, v in self.el.items()}
        a = el["sqrta"] ** 2
        n = np.sqrt(GM_GPS / a ** 3)
        M = el["m0"] + n * t
        E = solve_kepler(np.mod(M, 2 * np.pi), el["e"])
        nu = 2 * np.arctan2(np.sqrt(1 + el["e"]) * np.sin(E / 2), np.sqrt(1 - el["e"]) * np.cos(E / 2))
        u = nu + el["w"]
        r = a * (1 - el["e"] * np.cos(E))
        xp, yp = r * np.cos(u), r * np.sin(u)
        Om = el["omega0"] + (el["omegadot"] - OMEGA_GPS) * t
        ci = np.cos(el["i0"])
        return np.stack([xp * np.cos(Om) - yp * ci * np.sin(Om), xp * np.sin(Om) + yp * ci * np.cos(Om),
                         yp * np.sin(el["i0"])], -1)


def read_yuma(path=DEFAULT_ALMANAC) -> dict:
    """{'G01': {...}, ...} from a YUMA almanac; errors name the line."""
    names = {"ID": "id", "Health": "health", "Eccentricity": "e", "Time of Applicability(s)": "toa",
             "Orbital Inclination(rad)": "i0", "Rate of Right Ascen(r/s)": "omegadot", "SQRT(A)  (m 1/2)": "sqrta",
             "Right Ascen at Week(rad)": "omega0", "Argument of Perigee(rad)": "w", "Mean Anom(rad)": "m0",
             "Af0(s)": "af0", "Af1(s/s)": "af1", "week": "week"}
    out, cur = {}, None
    with open(path) as fh:
        for lineno, line in enumerate(fh, 1):
            s = line.strip()
            if not s:
                continue
            if s.startswith("****"):
                cur = {}
                continue
            if ":" not in s or cur is None:
                raise ValueError(f"{path}:{lineno}: not a YUMA almanac line: {s!r}")
            key, val = (x.strip() for x in s.split(":", 1))
            if key not in names:
                raise ValueError(f"{path}:{lineno}: unknown YUMA field {key!r}")
            try:
                cur[names[key]] = float(val)
            except ValueError:
                raise ValueError(f"{path}:{lineno}: field {key!r} is not numeric: {val!r}") from None
            if names[key] == "week":
                if "id" not in cur:
                    raise ValueError(f"{path}:{lineno}: almanac record without an ID")
                out[f"G{int(cur['id']):02d}"] = cur
                cur = None
    if not out:
        raise ValueError(f"{path}: no almanac records")
    return out


def almanac_constellation(rotation, path=DEFAULT_ALMANAC) -> AlmanacConstellation:
    return AlmanacConstellation(read_yuma(path), rotation)


# ----------------------------------------------------------------------------- SP3

def record_interval(ts, t):
    """(index k of the record interval [ts[k], ts[k+1]] holding each t, the fraction f of it), f in
    [0, 1]: the interval arithmetic of the clocks' linear interpolation and of their bridges."""
    t = np.asarray(t, float)
    k = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2)
    return k, np.clip((t - ts[k]) / (ts[k + 1] - ts[k]), 0.0, 1.0)


class SP3Constellation(GPSConstellation):
    """Precise orbits from an SP3-c/d file (positions in km, ITRF), Lagrange-interpolated."""

    def __init__(self, epoch0: Epoch, times, positions: dict, rotation, order: int = 10, clocks: dict | None = None):
        super().__init__(sorted(positions), rotation)
        self.ts = np.asarray(times, float)           # seconds past the rotation's epoch
        self.P = np.stack([positions[p] for p in self.prns])    # (nsat, ntime, 3), metres ITRF; NaN: bad
        self.order = order
        #: (nsat, ntime) satellite clock offsets [s]; NaN where the file flags them bad or gives none
        self.C = np.stack([clocks[p] for p in self.prns]) if clocks else np.full(self.P.shape[:2], np.nan)

    def clocks(self, idx, t, method: str = "linear"):
        """Satellite clock offsets [s] at t: ``linear`` between the two neighbouring records (the
        clocks' random walk makes a high-order fit of 15-minute clocks worse, not better), or
        ``lagrange`` (the orbit's 10-point interpolation, for comparison).  NaN where a record used
        is flagged bad: a satellite is never interpolated across a gap."""
        idx, t = np.asarray(idx), np.asarray(t, float)
        if np.min(t) < self.ts[0] or np.max(t) > self.ts[-1]:
            raise ValueError(f"time outside the SP3 span [{self.ts[0]:.0f}, {self.ts[-1]:.0f}] s")
        if method == "lagrange":
            return self._lagrange(self.C[:, :, None], idx, t)[:, 0]
        if method != "linear":
            raise ValueError(f"unknown clock interpolation {method!r}; use 'linear' or 'lagrange'")
        k, f = record_interval(self.ts, t)
        return (1.0 - f) * self.C[idx, k] + f * self.C[idx, k + 1]

    def clock_increment_variance(self):
        """(nsat,) the variance [s^2] of one record interval's increment of each satellite's clock,
        taken as a random walk: half that of the records' second differences, from a robust spread
        (so a cesium clock of an old satellite shows larger than a rubidium one); NaN with no records."""
        d2 = np.diff(self.C, 2, axis=1)
        med = np.nanmedian(d2, axis=1, keepdims=True)
        spread = 1.4826 * np.nanmedian(np.abs(d2 - med), axis=1)
        return 0.5 * spread ** 2

    def clock_sigma(self, idx, t, knots: int = 0):
        """The expected error [s] of the linear clock interpolation at t.  A clock that wanders like a
        random walk between records leaves, between two of them, a Brownian bridge: at the fraction f
        of the interval its variance is q f (1 - f), with q :meth:`clock_increment_variance`; zero at
        the records themselves.  With ``knots`` interior knots per interval estimated (a
        :class:`~measurements.modifiers.SatelliteClockBridge`), the bridge left between two knots."""
        idx, t = np.asarray(idx), np.asarray(t, float)
        q = self.clock_increment_variance()
        _, f = record_interval(self.ts, t)
        g = f * (knots + 1) - np.floor(np.minimum(f * (knots + 1), knots))
        return np.sqrt(q[idx] / (knots + 1) * g * (1.0 - g))

    def _lagrange(self, values, idx, t):
        """Lagrange interpolation of ``values`` (satellites, records, k) through the ``order`` records
        around each t.  The basis l_j(t) = prod_{k != j} (t - t_k) / prod_{k != j} (t_j - t_k): the
        numerators from prefix and suffix products of (t - t_k), the denominators once per window."""
        m = self.order
        i0 = np.clip(np.searchsorted(self.ts, t) - m // 2, 0, self.ts.size - m)
        nodes = i0[:, None] + np.arange(m)
        d = t[:, None] - self.ts[nodes]                                   # (N, m)
        pre = np.ones_like(d)
        suf = np.ones_like(d)
        pre[:, 1:] = np.cumprod(d[:, :-1], axis=1)
        suf[:, :-1] = np.cumprod(d[:, :0:-1], axis=1)[:, ::-1]
        w = pre * suf / self._denominators()[i0]
        return np.einsum("nm,nmk->nk", w, values[np.asarray(idx)[:, None], nodes])

    def _denominators(self):
        """prod_{k != j} (t_j - t_k) over each window of ``order`` records, (windows, order)."""
        den = getattr(self, "_den", None)
        if den is None:
            m = self.order
            win = self.ts[np.arange(self.ts.size - m + 1)[:, None] + np.arange(m)]
            diff = win[:, :, None] - win[:, None, :]
            diff[:, np.arange(m), np.arange(m)] = 1.0
            den = self._den = np.prod(diff, axis=2)
        return den

    def positions_itrf(self, idx, t):
        """ITRF positions (N,3); NaN where a record of the interpolation window is flagged bad."""
        t = np.asarray(t, float)
        if np.min(t) < self.ts[0] or np.max(t) > self.ts[-1]:
            raise ValueError(f"time outside the SP3 span [{self.ts[0]:.0f}, {self.ts[-1]:.0f}] s")
        return self._lagrange(self.P, idx, t)


BAD_CLOCK = 999999.0          #: SP3 writes 999999.999999 for a bad or missing clock [us]


def _sp3_records(path, epoch0):
    """(times, {prn: [xyz]}, {prn: [clock s]}, {prn: first line}) of one SP3 file; see :func:`read_sp3`."""
    times, pos, clk, first_line = [], {}, {}, {}
    system = "GPS"
    cur, seen = None, set()
    try:
        text = Path(path).read_bytes().decode("ascii")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not an ASCII SP3 file ({exc.reason} at byte {exc.start})") from None
    for lineno, line in enumerate(text.replace("\r\n", "\n").split("\n"), 1):
        if line.startswith("%c") and lineno < 20 and len(line) > 12:
            ts = line[9:12].strip()
            if ts in ("GPS", "UTC", "TAI"):
                system = ts
        if line.startswith("*"):
            # the seconds carry their decimals (SP3 writes F11.8): a line cut short inside the seconds
            # field would otherwise read as another, valid, epoch
            m = re.match(r"\*\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+\.\d+)\s*$", line)
            if not m:
                raise ValueError(f"{path}:{lineno}: bad SP3 epoch line {line.rstrip()!r}")
            y, mo, d, h, mi = (int(m[k]) for k in range(1, 6))
            try:
                e = Epoch(f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:00", system) + float(m[6])
            except ValueError as exc:
                raise ValueError(f"{path}:{lineno}: {exc}") from None
            t = e - epoch0
            if times and not t > times[-1]:
                raise ValueError(f"{path}:{lineno}: epoch does not follow the one before")
            cur = t
            times.append(cur)
            seen = set()
        elif line.startswith("PG"):
            if cur is None:
                raise ValueError(f"{path}:{lineno}: position record before the first epoch line")
            xyz, c = _sp3_position(line, path, lineno)
            prn = line[1:4].replace(" ", "0")
            if prn in seen:
                raise ValueError(f"{path}:{lineno}: {prn} given twice at this epoch")
            seen.add(prn)
            first_line.setdefault(prn, lineno)
            pos.setdefault(prn, []).append(xyz)
            clk.setdefault(prn, []).append(c)
    if not times:
        raise ValueError(f"{path}: no epochs found: not an SP3 file")
    for prn, v in pos.items():
        if len(v) != len(times):
            raise ValueError(f"{path}:{first_line[prn]}: {prn} has positions at {len(v)} of the {len(times)} epochs")
    return times, pos, clk, first_line


def _sp3_position(line, path, lineno):
    """(xyz [m] or NaN when flagged bad (0.000000), clock [s] or NaN when flagged bad or blank)."""
    fields = [line[4 + 14 * k:18 + 14 * k] for k in range(3)]
    if any(len(f) < 14 or decimals(f.strip()) != 6 for f in fields):
        raise ValueError(f"{path}:{lineno}: a position is not an SP3 field F14.6 (line cut short?): "
                         f"{line.rstrip()!r}")
    try:
        xyz = [float(f) * 1e3 for f in fields]
    except ValueError:
        raise ValueError(f"{path}:{lineno}: non-numeric position in {line.rstrip()!r}") from None
    if not all(math.isfinite(v) for v in xyz):
        raise ValueError(f"{path}:{lineno}: non-finite position in {line.rstrip()!r}")
    if all(v == 0.0 for v in xyz):
        xyz = [math.nan] * 3
    cf = line[46:60].strip()
    try:
        c = float(cf) if cf else math.nan
    except ValueError:
        raise ValueError(f"{path}:{lineno}: non-numeric clock {cf!r}") from None
    return xyz, (c * 1e-6 if math.isfinite(c) and abs(c) < BAD_CLOCK else math.nan)


def read_sp3(path, rotation, order: int = 10) -> SP3Constellation:
    """GPS satellites of one SP3-c/d file, or of consecutive files given as a list (time system GPS
    assumed unless the header says UTC/TAI), with their clocks.

    Refused, naming the file and line: a malformed or impossible epoch line, epochs that do not
    increase (within a file or from one file to the next), a position record before the first epoch, a
    non-numeric or non-finite position or clock, a satellite given twice at one epoch, and a satellite
    missing at some epoch (no silent drop).  Positions flagged bad (0.000000) and clocks flagged bad
    (999999.999999) become NaN: such a satellite is excluded near them, not interpolated across."""
    paths = list(path) if isinstance(path, (list, tuple)) else [path]
    epoch0 = rotation.epoch
    times, pos, clk = [], {}, {}
    for p in paths:
        tt, pp, cc, first = _sp3_records(p, epoch0)
        if times and tt[0] == times[-1]:                   # consecutive files may repeat the boundary epoch
            tt, pp, cc = tt[1:], {k: v[1:] for k, v in pp.items()}, {k: v[1:] for k, v in cc.items()}
        if times and tt and not tt[0] > times[-1]:
            raise ValueError(f"{p}: starts before the end of {paths[paths.index(p) - 1]}: give the files in time order")
        for prn in set(pos) | set(pp):
            if prn not in pp or prn not in pos and times:
                missing = p if prn not in pp else paths[0]
                raise ValueError(f"{missing}: {prn} is missing from this file but present in the others")
        for prn in pp:
            pos.setdefault(prn, []).extend(pp[prn])
            clk.setdefault(prn, []).extend(cc[prn])
        times.extend(tt)
    full = {p: np.array(v) for p, v in pos.items()}
    if not full:
        raise ValueError(f"{paths[0]}: no GPS satellite positions")
    return SP3Constellation(epoch0, times, full, rotation, order, {p: np.array(v) for p, v in clk.items()})


def write_sp3(path, constellation: GPSConstellation, t, epoch0: Epoch):
    """Write the constellation's ITRF positions at times t (GPS time system) as SP3-d (no clocks)."""
    prns = constellation.prns
    lines = ["#dP" + (epoch0 + float(t[0])).iso("GPS", 8)[:19].replace("-", " ").replace("T", " ") + f" {len(t):7d} ORBIT IGS14 HLM  ODKIT",
             "## 0000      0.00000000   900.00000000 00000 0.0000000000000",
             "+  " + f"{len(prns):3d}   " + "".join(prns),
             "%c G  cc GPS ccc cccc cccc cccc cccc ccccc ccccc ccccc ccccc", "/* written by odkit"]
    for ti in t:
        e = (epoch0 + float(ti)).iso("GPS", 8)
        y, mo, d = e[:4], e[5:7], e[8:10]
        h, mi, s = e[11:13], e[14:16], e[17:]
        lines.append(f"*  {y} {int(mo):2d} {int(d):2d} {int(h):2d} {int(mi):2d} {float(s):11.8f}")
        pe = constellation.positions_itrf(np.arange(len(prns)), np.full(len(prns), float(ti)))
        for p, xyz in zip(prns, pe):
            lines.append(f"P{p}" + "".join(f"{x / 1e3:14.6f}" for x in xyz) + "      0.000000")
    lines.append("EOF")
    atomic_write_text(path, "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------- light time

def light_time(r_rx, t_rx, transmitter, tol=1e-13, max_iter=10, before=None):
    """Solve |r_tx(t_rx - tau) - r_rx| = c tau for many links at once (inertial frame).

    ``transmitter(t)`` -> (N,3) positions.  ``before(t_rx, tau)``, when given, is used instead with the
    transmit time as the pair (receive time, light time): a trajectory that takes it keeps the
    light time's full precision, where t_rx - tau would round it to the resolution of t_rx (0.47 ns
    at 2.4e6 s, i.e. 3.6 um at 7.8 km/s).  Returns (rho, tau, r_tx, iterations, worst residual [m]).
    Raises RuntimeError naming the link if an iteration does not converge.
    """
    at = (lambda tau: before(t_rx, tau)) if before is not None else (lambda tau: transmitter(t_rx - tau))
    tau = np.full(t_rx.shape, 0.0)
    r_tx = at(tau)
    rho = np.linalg.norm(r_tx - r_rx, axis=-1)
    for it in range(1, max_iter + 1):
        tau_new = rho / C_LIGHT
        r_tx = at(tau_new)
        rho = np.linalg.norm(r_tx - r_rx, axis=-1)
        delta = np.abs(tau_new - tau)
        tau = tau_new
        if np.all(delta < tol):
            break
    resid = np.abs(rho - C_LIGHT * tau)
    # a change that stalls below STALL_S is a limit cycle, not a divergence: the dense output of two
    # neighbouring integration steps can differ by a fraction of a millimetre at their common end,
    # and a transmit time on that end flips between them
    if np.any(delta >= max(tol, STALL_S)):
        k = int(np.argmax(delta))
        raise LightTimeError(f"light-time iteration did not converge for link {k} at t = {t_rx[k]:.3f} s "
                           f"(last change {delta[k]:.3e} s after {max_iter} iterations)")
    return rho, tau, r_tx, it, float(resid.max()) if resid.size else 0.0
