"""Tracking simulator: measurement models + seeded noise, biases, gaps, outliers, cycle slips.

``simulate(trajectories, rotation, config, seed)`` returns (Measurements, report).
The report counts everything that was generated, dropped (gaps, elevation mask,
channel limit, sunlit-station filter) or corrupted (outliers, cycle slips), so
nothing disappears silently.  The same seed gives byte-identical data: every
random stream comes from ``numpy.random.SeedSequence(seed)`` spawned per type
and satellite in a fixed order.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from models.constants import C_LIGHT
from models.schema import NUMBER, JobError, Key, check_table

from .container import FLAG_OUTLIER, FLAG_SLIP, Measurements, MeasurementError
from .gps import GPSConstellation, almanac_constellation, read_sp3
from .geometry import gps_range, integrated_doppler, isl_instantaneous, kband_range, navigation_solution, slr_range
from .slr import load_stations

DEFAULTS = {
    "span": None,                       # [t0, t1] s; default: the trajectories' common span
    "gaps": [],                         # [[t0, t1], ...] s past the epoch: no data of any kind
    "gps_nav": {"enabled": False, "rate": 30.0, "sigma_position": 1.0, "velocity": False, "sigma_velocity": 0.05,
                "correlated_sigma": 0.0, "correlation_s": 600.0},
    "gps": {"enabled": True, "rate": 30.0, "sigma_code": 0.4, "sigma_phase": 0.007, "elevation_mask_deg": 5.0,
            "channels": 12, "clock_initial": 300.0, "clock_random_walk": 0.5, "slip_probability": 0.0,
            "ambiguity_range": 100.0, "antenna_rtn": [0.0, 0.0, 0.0], "sp3": None,
            "outlier_fraction_code": 0.0, "outlier_fraction_phase": 0.0, "outlier_min": 5.0, "outlier_max": 50.0,
            "phase_outlier_min": 0.05, "phase_outlier_max": 0.5,
            "orbit_error_m": 0.0, "clock_error_ns": 0.0, "error_correlation_s": 3600.0},
    "slr": {"enabled": True, "stations": "all", "sigma": 0.01, "elevation_mask_deg": 10.0, "normal_point": 5.0,
            "bias_sigma": 0.0, "pass_fraction": 1.0, "troposphere": True},
    "isl": {"enabled": False, "pairs": [], "kinds": ["kband_range", "isl_range_rate"], "rate": 5.0,
            "sigma_range": 1e-5, "sigma_range_rate": 1e-6, "sigma_owd": 1e-6, "count_interval": 4.0},
}


def _merge(base, user):
    """``base`` with ``user``'s values laid over it, table by table (the keys checked before)."""
    out = copy.deepcopy(base)
    for k, v in (user or {}).items():
        out[k] = _merge(base[k], v) if isinstance(base[k], dict) else v
    return out


def _n(**kw):
    return Key(NUMBER, **kw)


_RATE = dict(above=0.0, maximum=86400.0, unit="s")
#: the [tracking] table: every key's type and physical range (sigmas in metres or m/s, rates and
#: correlation times in seconds, fractions within [0, 1], masks in degrees)
TRACKING_KEYS = {
    "seed": Key(int, minimum=0, doc="the noise seed (a study's job key; the simulator takes it as an argument)"),
    "span": Key(list, items=NUMBER, length=2, minimum=0.0, unit="s"),
    "gaps": Key(list),
    "gps_nav": Key(dict, table={
        "enabled": Key(bool), "rate": _n(**_RATE), "sigma_position": _n(above=0.0, maximum=1e4, unit="m"),
        "velocity": Key(bool), "sigma_velocity": _n(above=0.0, maximum=100.0, unit="m/s"),
        "correlated_sigma": _n(minimum=0.0, maximum=1e4, unit="m"), "correlation_s": _n(above=0.0, maximum=1e7, unit="s")}),
    "gps": Key(dict, table={
        "enabled": Key(bool), "rate": _n(**_RATE), "sigma_code": _n(above=0.0, maximum=100.0, unit="m"),
        "sigma_phase": _n(above=0.0, maximum=1.0, unit="m"), "elevation_mask_deg": _n(minimum=-90.0, maximum=90.0),
        "channels": Key(int, minimum=1, maximum=100), "clock_initial": _n(minimum=0.0, maximum=1e6, unit="m"),
        "clock_random_walk": _n(minimum=0.0, maximum=1e4, unit="m/sqrt(s)"),
        "slip_probability": _n(minimum=0.0, maximum=1.0), "ambiguity_range": _n(minimum=0.0, maximum=1e7, unit="m"),
        "antenna_rtn": Key(list, items=NUMBER, length=3, minimum=-10.0, maximum=10.0, unit="m"), "sp3": Key(str),
        "outlier_fraction_code": _n(minimum=0.0, maximum=1.0), "outlier_fraction_phase": _n(minimum=0.0, maximum=1.0),
        "outlier_min": _n(minimum=0.0, maximum=1e6, unit="m"), "outlier_max": _n(minimum=0.0, maximum=1e6, unit="m"),
        "phase_outlier_min": _n(minimum=0.0, maximum=1e3, unit="m"),
        "phase_outlier_max": _n(minimum=0.0, maximum=1e3, unit="m"),
        "orbit_error_m": _n(minimum=0.0, maximum=1e4, unit="m"), "clock_error_ns": _n(minimum=0.0, maximum=1e6, unit="ns"),
        "error_correlation_s": _n(above=0.0, maximum=1e7, unit="s")}),
    "slr": Key(dict, table={
        "enabled": Key(bool), "stations": Key((str, list)), "sigma": _n(above=0.0, maximum=100.0, unit="m"),
        "elevation_mask_deg": _n(minimum=-90.0, maximum=90.0), "normal_point": _n(above=0.0, maximum=3600.0, unit="s"),
        "bias_sigma": _n(minimum=0.0, maximum=100.0, unit="m"), "pass_fraction": _n(minimum=0.0, maximum=1.0),
        "troposphere": Key(bool)}),
    "isl": Key(dict, table={
        "enabled": Key(bool), "pairs": Key(list), "kinds": Key(list, items=str, unique=True,
                                                           choices=("kband_range", "isl_range_rate", "isl_range",
                                                                    "owd_range_rate")),
        "rate": _n(**_RATE), "sigma_range": _n(above=0.0, maximum=100.0, unit="m"),
        "sigma_range_rate": _n(above=0.0, maximum=10.0, unit="m/s"), "sigma_owd": _n(above=0.0, maximum=10.0, unit="m/s"),
        "count_interval": _n(above=0.0, maximum=3600.0, unit="s")}),
}


def tracking_config(user: dict | None) -> dict:
    """Defaults overlaid with the user's table, checked against :data:`TRACKING_KEYS`: unknown keys,
    and numbers that cannot be right (a rate or sigma that is not positive, a fraction outside [0, 1],
    an elevation mask outside [-90, 90] deg), are errors naming the key."""
    try:
        check_table(dict(user or {}), TRACKING_KEYS, "tracking", "tracking")
    except JobError as exc:
        raise MeasurementError(str(exc).removeprefix("tracking: ")) from None
    return _merge(DEFAULTS, {k: v for k, v in (user or {}).items() if k != "seed"})


@dataclass
class Report:
    counts: dict = field(default_factory=dict)
    dropped: dict = field(default_factory=dict)
    corrupted: dict = field(default_factory=dict)
    light_time: dict = field(default_factory=dict)

    def add(self, table, key, n):
        d = getattr(self, table)
        d[key] = d.get(key, 0) + int(n)

    def as_dict(self):
        return {"counts": self.counts, "dropped": self.dropped, "corrupted": self.corrupted,
                "light_time": self.light_time}


def _in_gaps(t, gaps):
    m = np.zeros(t.shape, bool)
    for a, b in gaps:
        m |= (t >= a) & (t < b)
    return m


def _runs(mask):
    """(start, stop) index pairs of consecutive True values."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]))


def simulate(trajectories: dict, rotation, config: dict | None = None, seed: int = 1, epoch=None):
    cfg = tracking_config(config)
    epoch = epoch if epoch is not None else rotation.epoch
    names = list(trajectories)
    spans = [trajectories[n].span for n in names]
    t0 = max(min(s) for s in spans)
    t1 = min(max(s) for s in spans)
    if cfg["span"] is not None:
        a, b = cfg["span"]
        if a < t0 - 1e-9 or b > t1 + 1e-9:
            raise MeasurementError(f"tracking.span [{a}, {b}] s is outside the trajectories' span [{t0}, {t1}] s")
        t0, t1 = a, b
    gaps = [tuple(g) for g in cfg["gaps"]]
    ss = np.random.SeedSequence(seed)
    streams = iter(ss.spawn(64))
    report = Report()
    parts = []
    for name in names:
        traj = trajectories[name]
        rng_nav, rng_gps, rng_slr = (np.random.default_rng(next(streams)) for _ in range(3))
        if cfg["gps_nav"]["enabled"]:
            parts.append(_simulate_nav(name, traj, rotation, cfg["gps_nav"], t0, t1, gaps, rng_nav, report, epoch))
        if cfg["gps"]["enabled"]:
            parts.append(_simulate_gps(name, traj, rotation, cfg["gps"], t0, t1, gaps, rng_gps, report, epoch))
        if cfg["slr"]["enabled"]:
            parts.append(_simulate_slr(name, traj, rotation, cfg["slr"], t0, t1, gaps, rng_slr, report, epoch))
    if cfg["isl"]["enabled"]:
        pairs = cfg["isl"]["pairs"] or ([names[:2]] if len(names) >= 2 else [])
        for a, b in pairs:
            if a not in trajectories or b not in trajectories:
                raise MeasurementError(f"tracking.isl.pairs: unknown satellite in {[a, b]}; known: {names}")
            parts.append(_simulate_isl(a, b, trajectories[a], trajectories[b], cfg["isl"], t0, t1, gaps,
                                       np.random.default_rng(next(streams)), report, epoch))
    parts = [p for p in parts if p is not None and len(p)]
    if not parts:
        meas = Measurements(epoch)
    else:
        meas = Measurements.concat(parts).sorted()
    meas.meta = {"seed": seed, "report": report.as_dict()}
    return meas, report


# ---------------------------------------------------------------------------- correlated errors

def gauss_markov(rng, t, sigma, tau, n=1):
    """``n`` first-order Gauss-Markov series (stationary standard deviation ``sigma``, correlation
    time ``tau`` s) at the times ``t``, shape (len(t), n); exact discretisation for any spacing."""
    t = np.asarray(t, float)
    out = np.empty((t.size, n))
    if not t.size:
        return out
    out[0] = rng.normal(size=n) * sigma
    phi = np.exp(-np.diff(t) / tau)
    q = sigma * np.sqrt(1.0 - phi ** 2)
    w = rng.normal(size=(t.size - 1, n))
    for k in range(1, t.size):
        out[k] = phi[k - 1] * out[k - 1] + q[k - 1] * w[k - 1]
    return out


class ProductError(GPSConstellation):
    """A GPS constellation as it really is, against the product the estimators use: each satellite's
    ITRF position carries a Gauss-Markov orbit error (``orbit_m`` per axis) and its clock an error
    (``clock_ns``), both correlated over ``tau`` s along the satellite's pass.  The errors are drawn
    on a 60 s grid over [t0, t1] (with a margin for the light time) and interpolated linearly."""

    def __init__(self, base, rng, t0, t1, orbit_m, clock_ns, tau, step=60.0):
        super().__init__(base.prns, base.rotation)
        self.base = base
        self.grid = np.arange(t0 - 2 * step, t1 + 3 * step, step)
        ns = len(self.prns)
        self.orbit = np.stack([gauss_markov(rng, self.grid, orbit_m, tau, 3) for _ in range(ns)]) if orbit_m > 0 \
            else np.zeros((ns, self.grid.size, 3))
        self.clock = np.stack([gauss_markov(rng, self.grid, clock_ns * 1e-9 * C_LIGHT, tau, 1)[:, 0]
                               for _ in range(ns)]) if clock_ns > 0 else np.zeros((ns, self.grid.size))

    def _interp(self, table, idx, t):
        k = np.clip(((t - self.grid[0]) / (self.grid[1] - self.grid[0])).astype(np.int64), 0, self.grid.size - 2)
        f = (t - self.grid[k]) / (self.grid[1] - self.grid[0])
        a, b = table[idx, k], table[idx, k + 1]
        return a + (f[:, None] if a.ndim == 2 else f) * (b - a)

    def positions_itrf(self, idx, t):
        idx, t = np.asarray(idx), np.asarray(t, float)
        return self.base.positions_itrf(idx, t) + self._interp(self.orbit, idx, t)

    def clock_m(self, idx, t):
        """The satellite clock error [m] the product does not hold (signal emitted early when positive)."""
        return self._interp(self.clock, np.asarray(idx), np.asarray(t, float))


# ---------------------------------------------------------------------------- navigation solutions

def _grid(t0, t1, rate, gaps, report, key):
    t = np.arange(np.ceil(t0 / rate) * rate, t1 + 1e-9, rate)
    g = _in_gaps(t, gaps)
    report.add("dropped", f"{key}: in data gaps", g.sum())
    return t[~g]


def _simulate_nav(name, traj, rotation, c, t0, t1, gaps, rng, report, epoch):
    t = _grid(t0, t1, c["rate"], gaps, report, f"nav {name}")
    vals, _ = navigation_solution(traj, rotation, t, c["velocity"])
    kinds = ["nav_x", "nav_y", "nav_z"] + (["nav_vx", "nav_vy", "nav_vz"] if c["velocity"] else [])
    sig = [c["sigma_position"]] * 3 + ([c["sigma_velocity"]] * 3 if c["velocity"] else [])
    noisy = vals + rng.normal(size=vals.shape) * np.array(sig)
    if c["correlated_sigma"] > 0:            # the navigation filter's slowly varying error, per axis
        noisy[:, :3] += gauss_markov(rng, t, c["correlated_sigma"], c["correlation_s"], 3)
        report.add("corrupted", f"nav {name}: correlated error (sigma {c['correlated_sigma']} m)", t.size)
    n = t.size
    report.add("counts", "nav", n * len(kinds))
    return Measurements(epoch, np.repeat(t, len(kinds)), np.tile(kinds, n), noisy.ravel(), np.tile(sig, n),
                        np.full(n * len(kinds), name, object), np.full(n * len(kinds), "ITRF", object))


# ---------------------------------------------------------------------------- GPS code and phase

def _tracked(name, traj, gps, t, c, report):
    """(epochs, satellites) mask of the GPS satellites tracked: above the elevation mask (geometric
    elevation; no light time needed to decide), the highest ones when there are more than channels."""
    ns, ne = len(gps.prns), t.size
    x = traj.state(t)
    up = x[:, :3] / np.linalg.norm(x[:, :3], axis=1)[:, None]
    pg = gps.positions(np.tile(np.arange(ns), ne), np.repeat(t, ns)).reshape(ne, ns, 3)
    los = pg - x[:, None, :3]
    elev = np.arcsin(np.clip(np.einsum("esk,ek->es", los / np.linalg.norm(los, axis=2)[:, :, None], up), -1, 1))
    mask = elev >= np.radians(c["elevation_mask_deg"])
    report.add("dropped", f"gps {name}: below the elevation mask", np.sum((elev > 0) & ~mask))
    over = 0
    if c["channels"]:
        order = np.argsort(-np.where(mask, elev, -10.0), axis=1)
        rank = np.empty_like(order)
        np.put_along_axis(rank, order, np.arange(ns)[None, :].repeat(ne, 0), axis=1)
        keep = mask & (rank < c["channels"])
        over = int(np.sum(mask & ~keep))
        mask = keep
    report.add("dropped", f"gps {name}: over the channel limit", over)
    return mask


def _phase_arcs(e_idx, s_idx, ns, slip_probability, rng):
    """Phase arcs per satellite over consecutive epochs, a new one after a gap or a cycle slip:
    (arc id per row, flags with FLAG_SLIP, number of arcs, number of slips)."""
    n = e_idx.size
    arc = np.full(n, -1, np.int64)
    flag = np.zeros(n, np.int64)
    next_arc, slips = 0, 0
    for s in range(ns):
        sel = np.nonzero(s_idx == s)[0]
        if not sel.size:
            continue
        new = np.concatenate([[True], np.diff(e_idx[sel]) > 1])
        slip = rng.random(sel.size) < slip_probability
        slip[new] = False
        slips += int(slip.sum())
        ids = next_arc + np.cumsum(new | slip) - 1
        next_arc = int(ids[-1]) + 1
        arc[sel] = ids
        flag[sel[slip]] |= FLAG_SLIP
    return arc, flag, next_arc, slips


def _add_outliers(values, flags, fraction, low, high, rng):
    """Add outliers of random sign and size in [low, high] to a ``fraction`` of ``values`` (in place);
    returns ``flags`` with FLAG_OUTLIER set on them."""
    k = rng.random(values.size) < fraction
    values[k] += rng.choice([-1.0, 1.0], k.sum()) * rng.uniform(low, high, k.sum())
    flags[k] |= FLAG_OUTLIER
    return flags


def _simulate_gps(name, traj, rotation, c, t0, t1, gaps, rng, report, epoch):
    gps = read_sp3(c["sp3"], rotation) if c["sp3"] else almanac_constellation(rotation)
    t = _grid(t0, t1, c["rate"], gaps, report, f"gps {name}")
    clock_error = None
    if c["orbit_error_m"] > 0 or c["clock_error_ns"] > 0:
        # the truth constellation differs from the one the estimators are given by a product error
        gps = ProductError(gps, np.random.default_rng(rng.integers(2 ** 63)), t0, t1, c["orbit_error_m"],
                           c["clock_error_ns"], c["error_correlation_s"])
        clock_error = gps.clock_m
        report.add("corrupted", f"gps {name}: GPS orbit ({c['orbit_error_m']} m) and clock "
                                f"({c['clock_error_ns']} ns) product errors", t.size)
    ns, ne = len(gps.prns), t.size
    mask = _tracked(name, traj, gps, t, c, report)
    e_idx, s_idx = np.nonzero(mask)
    tk = t[e_idx]
    g = gps_range(traj, gps, tk, s_idx, c["antenna_rtn"] if any(c["antenna_rtn"]) else None)
    report.light_time[f"gps {name}"] = {"iterations": g["iterations"], "worst_residual_m": g["residual"]}
    # receiver clock: random walk per epoch [m]
    dt = np.diff(t, prepend=t[0])
    clock = c["clock_initial"] * (2 * rng.random() - 1) + np.cumsum(rng.normal(size=ne) * c["clock_random_walk"] * np.sqrt(dt))
    clk = clock[e_idx]
    n = tk.size
    arc, flag, n_arcs, slips = _phase_arcs(e_idx, s_idx, ns, c["slip_probability"], rng)
    amb_arc = rng.uniform(-c["ambiguity_range"], c["ambiguity_range"], n_arcs)
    amb = amb_arc[arc]
    report.add("corrupted", f"gps {name}: cycle slips", slips)
    code = g["rho"] + clk + rng.normal(size=n) * c["sigma_code"]
    phase = g["rho"] + clk + amb + rng.normal(size=n) * c["sigma_phase"]
    if clock_error is not None:
        code -= clock_error(s_idx, tk)
        phase -= clock_error(s_idx, tk)
    fc = _add_outliers(code, np.zeros(n, np.int64), c["outlier_fraction_code"], c["outlier_min"],
                       c["outlier_max"], rng)
    fp = _add_outliers(phase, flag.copy(), c["outlier_fraction_phase"], c["phase_outlier_min"],
                       c["phase_outlier_max"], rng)
    report.add("corrupted", f"gps {name}: code outliers", int(np.sum((fc & FLAG_OUTLIER) != 0)))
    report.add("corrupted", f"gps {name}: phase outliers", int(np.sum((fp & FLAG_OUTLIER) != 0)))
    report.add("counts", f"gps {name}: code", n)
    report.add("counts", f"gps {name}: phase", n)
    report.counts[f"gps {name}: phase arcs"] = n_arcs
    report.counts[f"gps {name}: visible per epoch (mean)"] = round(float(np.mean(np.sum(mask, 1))), 2)
    prn = np.array(gps.prns, object)[s_idx]
    sat = np.full(n, name, object)
    m_code = Measurements(epoch, tk, np.full(n, "gps_code", object), code, np.full(n, c["sigma_code"]), sat, prn,
                          np.full(n, -1), fc)
    m_phase = Measurements(epoch, tk, np.full(n, "gps_phase", object), phase, np.full(n, c["sigma_phase"]), sat, prn,
                           arc, fp)
    # truth values kept for checks (not used by estimators): the clock per epoch and ambiguity per arc
    m_code.meta = {f"truth {name} clock_m": dict(zip(map(float, t), map(float, clock)))}
    return Measurements.concat([m_code, m_phase])


# ---------------------------------------------------------------------------- SLR

def _simulate_slr(name, traj, rotation, c, t0, t1, gaps, rng, report, epoch):
    stations = load_stations()
    codes = list(stations) if c["stations"] == "all" else [str(s) for s in c["stations"]]
    for code in codes:
        if code not in stations:
            raise MeasurementError(f"tracking.slr.stations: unknown station {code!r}; known: "
                                   + ", ".join(f"{k} ({v.name})" for k, v in stations.items()))
    t = _grid(t0, t1, c["normal_point"], gaps, report, f"slr {name}")
    x = traj.state(t)
    Ms = np.stack([rotation.matrix(float(ti)) for ti in t])
    ri = np.einsum("nij,nj->ni", Ms, x[:, :3])
    parts = []
    pass_id = 0
    for code in codes:
        st = stations[code]
        los = ri - st.r_itrf
        elev = np.arcsin(np.clip((los / np.linalg.norm(los, axis=1)[:, None]) @ st.up(), -1, 1))
        vis = elev >= np.radians(c["elevation_mask_deg"])
        runs = _runs(vis)
        tracked = [r for r in runs if rng.random() < c["pass_fraction"]]
        report.add("dropped", f"slr {name}: passes not tracked", len(runs) - len(tracked))
        bias = rng.normal() * c["bias_sigma"] if c["bias_sigma"] else 0.0
        for a, b in tracked:
            tt = t[a:b]
            out = slr_range(traj, st, rotation, tt, bias=bias, troposphere=c["troposphere"])
            v = out["value"] + rng.normal(size=tt.size) * c["sigma"]
            n = tt.size
            parts.append(Measurements(epoch, tt, np.full(n, "slr_range", object), v, np.full(n, c["sigma"]),
                                      np.full(n, name, object), np.full(n, code, object), np.full(n, pass_id)))
            report.light_time[f"slr {name}"] = {"iterations": out["iterations"], "worst_residual_m": out["residual"]}
            pass_id += 1
    report.counts[f"slr {name}: passes"] = pass_id
    report.add("counts", f"slr {name}: normal points", sum(len(p) for p in parts))
    return Measurements.concat(parts) if parts else None


# ---------------------------------------------------------------------------- inter-satellite links

def _simulate_isl(a, b, ta, tb, c, t0, t1, gaps, rng, report, epoch):
    h = c["count_interval"]
    t = _grid(t0 + h + 1.0, t1, c["rate"], gaps, report, f"isl {a}-{b}")      # room for h and the light time
    n = t.size
    parts = []
    for kind in c["kinds"]:
        if kind in ("isl_range", "isl_range_rate"):
            inst = isl_instantaneous(ta, tb, t)
            val = inst["range"] if kind == "isl_range" else inst["range_rate"]
            sig = c["sigma_range"] if kind == "isl_range" else c["sigma_range_rate"]
        elif kind == "kband_range":
            bias = rng.uniform(-1e4, 1e4)                      # one arc: the ambiguous K-band bias
            val, _, info = kband_range(ta, tb, t, bias)
            sig = c["sigma_range"]
            report.light_time[f"isl {a}-{b} kband"] = {"iterations": max(info["iterations"]),
                                                        "worst_residual_m": max(info["residual_m"])}
        elif kind == "owd_range_rate":
            od = integrated_doppler(ta, tb, t, h)
            val, sig = od["rate"], c["sigma_owd"]
            report.light_time[f"isl {a}-{b} one-way Doppler"] = {"iterations": od["iterations"],
                                                                  "worst_residual_m": od["residual_m"]}
        else:
            raise MeasurementError(f"tracking.isl.kinds: unknown kind {kind!r} "
                                   "(isl_range, isl_range_rate, kband_range, owd_range_rate)")
        v = val + rng.normal(size=n) * sig
        parts.append(Measurements(epoch, t, np.full(n, kind, object), v, np.full(n, sig), np.full(n, a, object),
                                  np.full(n, b, object), np.zeros(n, np.int64)))
        report.add("counts", f"isl {a}-{b}: {kind}", n)
    return Measurements.concat(parts)
