"""Measurement modifiers: corrections layered on a bare geometric model, each owning its Parameters.

A modifier applies to some measurement ``kinds``.  ``apply(ctx, rows, prediction, sel)``
adds its correction to the rows ``sel`` of ``prediction.value`` (and its state
partials to ``prediction.H``) in place -- ``sel`` indexes ``rows``: the rows of its
kinds -- and returns the parameter columns it contributes: a list of
``(local_rows, parameter, partial)``.  ``with_parameters=False`` (asked by
an estimator that carries these quantities as its own states or variables)
applies only the modifiers without parameters.

* :class:`Troposphere` -- Marini-Murray delay for laser ranges (no parameters);
* :class:`RangeBias` -- one bias per SLR station;
* :class:`PhaseAmbiguity` -- one float ambiguity per GPS carrier-phase arc;
* :class:`ReceiverClock` -- one clock per GPS epoch; estimators eliminate it or carry it as a state,
  so its values are not Parameters (a day holds thousands);
* :class:`AntennaOffset` -- the GNSS antenna's offset from the centre of mass in RTN;
* :class:`SatelliteClockBridge` -- the GPS satellite clocks' departure from their linear interpolation
  between records, as a Brownian bridge sampled at knots;
* real two-way laser ranges (:mod:`measurements.laser`): :class:`MendesPavlis` (the ILRS
  troposphere from each pass's meteorological records, at the laser wavelength),
  :class:`StationTides` (IERS solid-tide station displacement along the line of sight),
  :class:`Shapiro` (relativistic delay), :class:`CentreOfMass` (a spherical satellite's reflector
  offset), :class:`ReflectorOffset` (the reflector's offset in a yaw-steering body frame), and
  :class:`PassBias` (one bias per pass).  Two-way ranges carry each leg's correction once: the
  value is half the round trip.

>>> b = RangeBias(["7090", "7839"], sigma=0.05)
>>> [p.name for p in b.parameters]
['slr_bias[7090]', 'slr_bias[7839]']
"""
from __future__ import annotations

import numpy as np

from models.frames import rtn_matrix
from models.parameters import Parameter

from .geometry import elevation_delay, marini_murray_delay
from .gps import record_interval
from .laser import ground_track_axes, mendes_pavlis, shapiro_delay, solid_tide_displacement, standard_meteo

__all__ = ["Modifier", "Troposphere", "RangeBias", "PhaseAmbiguity", "ReceiverClock", "AntennaOffset",
           "MendesPavlis", "StationTides", "Shapiro", "CentreOfMass", "ReflectorOffset",
           "PassBias", "SatelliteClockBridge"]


class Modifier:
    kinds: tuple = ()
    has_parameters = True

    def __init__(self):
        self.parameters: list[Parameter] = []

    def apply(self, ctx, rows, prediction, sel):
        raise NotImplementedError


class Troposphere(Modifier):
    """Marini-Murray tropospheric delay of a two-way laser range, standard meteorology at the station."""
    kinds = ("slr_range",)
    has_parameters = False

    def apply(self, ctx, rows, prediction, sel):
        for j, station, geometry in prediction.info["stations"]:
            delay, dH = marini_murray_delay(geometry, station)
            prediction.value[j] += delay
            prediction.H[j] += dH
        return []


class _GroupBias(Modifier):
    """A constant range bias per group of laser ranges, named ``<prefix>[group]``, a-priori ``sigma``;
    subclasses say which group a row belongs to."""
    kinds = ("slr_range",)
    prefix = ""

    def __init__(self, groups, sigma=1.0, estimated=True):
        super().__init__()
        self.by_group = {}
        for g in groups:
            p = Parameter(f"{self.prefix}[{g}]", 0.0, scale=0.01, sigma=sigma, estimated=estimated)
            self.by_group[g] = p
            self.parameters.append(p)

    def _groups(self, ctx, rows):
        raise NotImplementedError

    def apply(self, ctx, rows, prediction, sel):
        cols = []
        groups = self._groups(ctx, rows[sel])
        for g, p in self.by_group.items():
            j = sel[groups == g]
            if j.size:
                prediction.value[j] += p.value
                cols.append((j, p, np.ones(j.size)))
        return cols


class RangeBias(_GroupBias):
    """A constant range bias per station (``slr_bias[code]``), a-priori ``sigma``."""
    prefix = "slr_bias"

    @property
    def by_station(self):
        return self.by_group

    def _groups(self, ctx, rows):
        return ctx.measurements.other[rows]


class PhaseAmbiguity(Modifier):
    """One float ambiguity [m] per carrier-phase arc (``amb[arc]``), a-priori ``sigma``."""
    kinds = ("gps_phase",)

    def __init__(self, arcs, sigma=1e3):
        super().__init__()
        self.by_arc = {}
        for a in arcs:
            p = Parameter(f"amb[{int(a)}]", 0.0, scale=0.01, sigma=sigma, estimated=True)
            self.by_arc[int(a)] = p
            self.parameters.append(p)

    def apply(self, ctx, rows, prediction, sel):
        arcs = ctx.measurements.arc[rows[sel]]
        cols = []
        for a in dict.fromkeys(arcs):
            j = sel[arcs == a]
            p = self.by_arc[int(a)]
            prediction.value[j] += p.value
            cols.append((j, p, np.ones(j.size)))
        return cols


class ReceiverClock(Modifier):
    """The receiver clock [m], one per epoch common to the code and phase of that epoch.

    ``group[row]`` numbers the epochs (-1: not a GPS row); ``times`` are their time tags.
    The clock enters with partial 1; batch least squares eliminates it epoch by epoch, the
    filters and the factor graph carry it as a state or a variable."""
    kinds = ("gps_code", "gps_phase")
    has_parameters = False

    def __init__(self, measurements):
        super().__init__()
        m = measurements
        gps_rows = np.isin(m.kind, self.kinds)
        self.group = np.full(len(m), -1, np.int64)
        if gps_rows.any():
            times, inv = np.unique(np.round(m.t[gps_rows], 6), return_inverse=True)
            self.group[gps_rows] = inv
            self.times = times
        else:
            self.times = np.zeros(0)

    @property
    def count(self):
        return self.times.size

    def apply(self, ctx, rows, prediction, sel):
        return []                 # the clock's value and column belong to the estimator


class AntennaOffset(Modifier):
    """The GNSS antenna phase centre's offset from the centre of mass, in RTN [m] (``antenna.R|T|N``).

    The geometric model is evaluated at the offset point (``ctx.antenna_rtn``); the partials with
    respect to the offset are the position partials rotated into RTN."""
    kinds = ("gps_code", "gps_phase")

    def __init__(self, rtn=(0.0, 0.0, 0.0), sigma=0.01, estimated=False):
        super().__init__()
        self.parameters = [Parameter(f"antenna.{ax}", v, scale=0.01, sigma=sigma, estimated=estimated)
                           for ax, v in zip("RTN", rtn)]

    @property
    def rtn(self):
        return np.array([p.value for p in self.parameters])

    def apply(self, ctx, rows, prediction, sel):
        x = prediction.info["state"][sel]
        R = rtn_matrix(x[:, :3], x[:, 3:])                       # rows R, T, N
        d = np.einsum("ni,nji->nj", prediction.H[sel, :3], R)   # d value / d offset_rtn
        return [(sel, p, d[:, k]) for k, p in enumerate(self.parameters)]


class SatelliteClockBridge(Modifier):
    """The GPS satellite clocks between their records, estimated: the clock's departure from the
    straight line between two records is, for a clock that wanders as a random walk, a Brownian
    bridge -- zero at both records, variance q f (1 - f) at the fraction f of the interval, with q the
    variance of one interval's increment.  The bridge is sampled at ``knots`` interior knots
    (f = 1/(n+1) ... n/(n+1)) and interpolated linearly between them and the records; its knot values
    are b = L z with L the Cholesky factor of the bridge's covariance q min(f_i, f_j)(1 - max(f_i, f_j)),
    so the parameters z (``clk[PRN@interval.j]``) have unit a-priori sigmas and no correlation.

    One set per satellite and record interval holding rows: a day of 15-minute clocks seen from a
    low orbit holds about a thousand.  Each enters only its interval's rows of its satellite, code
    and phase alike (both see the same clock), so its columns are sparse in the normal equations.
    ``times``: the record times [s] on the measurements' time scale; ``variance``: q [m^2] by PRN."""
    kinds = ("gps_code", "gps_phase")

    def __init__(self, measurements, times, variance, knots=2):
        super().__init__()
        m = measurements
        self.ts = np.asarray(times, float)
        self.knots = int(knots)
        f = np.arange(1, self.knots + 1) / (self.knots + 1.0)
        self._L = np.linalg.cholesky(np.minimum.outer(f, f) * (1.0 - np.maximum.outer(f, f)))
        self.sigma = {str(p): float(np.sqrt(v)) for p, v in variance.items() if np.isfinite(v) and v > 0}
        rows = np.flatnonzero(np.isin(m.kind, self.kinds) & np.isin(m.other, list(self.sigma)))
        k, frac = record_interval(self.ts, m.t[rows])
        # per measurement row, once: its (satellite, interval) block (-1: none) and its knot weights
        keys = list(zip(k.tolist(), m.other[rows].tolist()))
        index, self._blocks_of, self._scaled_L = {}, [], []
        for kk, prn in sorted(set(keys)):
            ps = [Parameter(f"clk[{prn}@{kk}.{j}]", 0.0, scale=1.0, sigma=1.0, estimated=True)
                  for j in range(self.knots)]
            index[(kk, prn)] = len(self._blocks_of)
            self._blocks_of.append(ps)
            self._scaled_L.append(self.sigma[prn] * self._L)
            self.parameters.extend(ps)
        self._block = np.full(len(m), -1, np.int64)
        self._block[rows] = [index[key] for key in keys]
        self._hat = np.zeros((len(m), self.knots))
        self._hat[rows] = self._hats(frac)

    def _hats(self, f):
        """(N, knots) the linear interpolation weights of each knot at fractions f (zero at the records)."""
        x = f * (self.knots + 1.0)
        return np.clip(1.0 - np.abs(x[:, None] - np.arange(1, self.knots + 1)[None, :]), 0.0, None)

    def _blocks(self, m, rows):
        """(positions in ``rows``, the interval's parameters, d value / d z) per satellite and interval;
        ``rows`` index the measurements the bridge was built on."""
        if len(m) != self._block.size:
            raise ValueError("the clock bridge was built on other measurements")
        b = self._block[rows]
        keep = np.flatnonzero(b >= 0)
        order = keep[np.argsort(b[keep], kind="stable")]
        bounds = np.flatnonzero(np.diff(b[order])) + 1
        for i in np.split(order, bounds) if order.size else []:
            blk = int(b[i[0]])
            yield i, self._blocks_of[blk], self._hat[rows[i]] @ self._scaled_L[blk]

    def values(self, ctx, rows) -> np.ndarray:
        """The estimated clock departure [m] at ``rows`` (zero at rows of other kinds)."""
        rows = np.asarray(rows)
        out = np.zeros(rows.size)
        gps = np.flatnonzero(np.isin(ctx.measurements.kind[rows], self.kinds))
        for i, ps, P in self._blocks(ctx.measurements, rows[gps]):
            out[gps[i]] = P @ np.array([q.value for q in ps])
        return out

    def apply(self, ctx, rows, prediction, sel):
        cols = []
        for i, ps, P in self._blocks(ctx.measurements, rows[sel]):
            prediction.value[sel[i]] += P @ np.array([q.value for q in ps])
            cols.extend((sel[i], q, P[:, j]) for j, q in enumerate(ps))
        return cols


# ============================================================================ real laser ranges
def _slr_legs(prediction, sel):
    """(rows of prediction within sel, station, geometry) per station leg of an SLR prediction."""
    inside = np.zeros(prediction.value.size, bool)
    inside[sel] = True
    for j, station, geometry in prediction.info["stations"]:
        keep = inside[j]
        if np.any(keep):
            yield j, keep, station, geometry


class MendesPavlis(Modifier):
    """Mendes-Pavlis zenith delay with FCULa mapping (the ILRS standard) from the meteorological
    records: ``meteo[arc] = (t, pressure hPa, temperature K, humidity %)`` arrays per pass (measurement
    ``arc``), interpolated linearly to each range; a pass without records uses the standard
    atmosphere at the station's height (``fallback_arcs`` lists them, for the report)."""
    kinds = ("slr_range",)
    has_parameters = False

    def __init__(self, meteo: dict, wavelength_um=0.532):
        super().__init__()
        self.meteo = meteo
        self.wavelength_um = wavelength_um
        self.fallback_arcs = set()

    def _met(self, ctx, rows, station):
        arcs = ctx.measurements.arc[rows]
        t = ctx.measurements.t[rows]
        P, T, H = np.empty(rows.size), np.empty(rows.size), np.empty(rows.size)
        for a in np.unique(arcs):
            k = arcs == a
            rec = self.meteo.get(int(a))
            if rec is None or len(rec[0]) == 0:
                self.fallback_arcs.add(int(a))
                P[k], T[k], H[k] = standard_meteo(station.height)
                continue
            tt, pp, te, hu = (np.asarray(x, float) for x in rec)
            P[k], T[k], H[k] = np.interp(t[k], tt, pp), np.interp(t[k], tt, te), np.interp(t[k], tt, hu)
        return P, T, H

    def apply(self, ctx, rows, prediction, sel):
        for j, keep, station, geometry in _slr_legs(prediction, sel):
            P, T, H = self._met(ctx, rows[j], station)
            delay, dH = elevation_delay(geometry, station, lambda e: mendes_pavlis(
                e, station.lat, station.height, P, T, H, self.wavelength_um))
            prediction.value[j[keep]] += delay[keep]
            prediction.H[j[keep]] += dH[keep]
        return []


class StationTides(Modifier):
    """The solid Earth tide displacement of the station (IERS 2010 step 1, tide-free) projected on the
    line of sight: the range shortens by d . u (u from the station to the satellite, Earth-fixed)."""
    kinds = ("slr_range",)
    has_parameters = False

    def __init__(self, ephemeris):
        super().__init__()
        self.ephemeris = ephemeris

    def apply(self, ctx, rows, prediction, sel):
        t_all = ctx.measurements.t[rows]
        for j, keep, station, geometry in _slr_legs(prediction, sel):
            for k in np.nonzero(keep)[0]:
                t = float(t_all[j[k]])
                M = geometry["rotations"][k]
                d = solid_tide_displacement(station.r_itrf, M @ self.ephemeris.sun(t), M @ self.ephemeris.moon(t))
                u = geometry["los_itrf"][k] / np.linalg.norm(geometry["los_itrf"][k])
                prediction.value[j[k]] -= float(d @ u)
        return []


class Shapiro(Modifier):
    """The relativistic (Shapiro) delay of each leg in the Earth's field."""
    kinds = ("slr_range",)
    has_parameters = False

    def apply(self, ctx, rows, prediction, sel):
        for j, keep, station, geometry in _slr_legs(prediction, sel):
            for k in np.nonzero(keep)[0]:
                sat = station.r_itrf + geometry["los_itrf"][k]
                prediction.value[j[k]] += shapiro_delay(station.r_itrf, sat)
        return []


class CentreOfMass(Modifier):
    """The satellite's retroreflectors sit ``offset`` metres closer to the station than its centre of
    mass (LAGEOS: 0.251 m): the range to the centre of mass is that much longer than the measured one."""
    kinds = ("slr_range",)
    has_parameters = False

    def __init__(self, offset: float):
        super().__init__()
        self.offset = float(offset)

    def apply(self, ctx, rows, prediction, sel):
        prediction.value[sel] -= self.offset
        return []


class ReflectorOffset(Modifier):
    """The retroreflector of a nadir-pointing satellite ``offset`` metres from its centre of mass, in
    the yaw-steering body frame of :func:`~measurements.laser.ground_track_axes` (x along the ground
    track, z to nadir): the range to the reflector is the range to the centre of mass plus the
    offset's projection on the line of sight.  Its three components (``reflector.x|y|z``) may be
    estimated.  On a multi-day arc the along-track component is near a shift of the orbit in time
    and the nadir component near the station biases; the cross-track one is well determined."""
    kinds = ("slr_range",)

    def __init__(self, offset=(0.0, 0.0, 0.0), sigma=1.0, estimated=False):
        super().__init__()
        self.parameters = [Parameter(f"reflector.{ax}", float(v), scale=0.01, sigma=sigma, estimated=estimated)
                           for ax, v in zip("xyz", offset)]
        self.has_parameters = estimated

    @property
    def offset(self):
        return np.array([p.value for p in self.parameters])

    def apply(self, ctx, rows, prediction, sel):
        cols = []
        omega = ctx.rotation.omega
        for j, keep, station, geometry in _slr_legs(prediction, sel):
            k = np.nonzero(keep)[0]
            axes = ground_track_axes(geometry["r_bounce"][k], geometry["v_bounce"][k], omega)
            u = geometry["u_down"][k]
            d = np.stack([np.einsum("ij,ij->i", u, a) for a in axes], axis=1)     # d range / d offset
            prediction.value[j[k]] += d @ self.offset
            cols.extend((j[k], p, d[:, i]) for i, p in enumerate(self.parameters))
        return cols


class PassBias(_GroupBias):
    """A constant range bias per pass (measurement ``arc``), ``slr_pass_bias[arc]``."""
    prefix = "slr_pass_bias"

    def __init__(self, arcs, sigma=1.0, estimated=True):
        super().__init__([int(a) for a in arcs], sigma, estimated)

    @property
    def by_arc(self):
        return self.by_group

    def _groups(self, ctx, rows):
        return ctx.measurements.arc[rows]
