"""One drag-free case as a resumable simulation: its inputs built from a job case, chunked runs of
:func:`dynamics.simulate_chunk`, and the figures of one orbit (Tables 4.6-4.7)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.ephemeris import DE421Ephemeris
from models.spaceweather import celestrak_space_weather, kp_from_ap
from models.time import Epoch

from . import dynamics as D

#: m/s^2, g_e of the fuel rate (eq. 4.25).  The study's rate, 0.0081633 kg/s for 16 N and Isp 200 s,
#: which its fuel figures use (43.793 s x 0.0081633 = 0.35749 kg), is 16 / (9.80 x 200); its text
#: writes 9.81, which would give 0.0081549.  The rate is kept.
G0 = 9.80


@dataclass
class Physical:
    """The satellite, thrusters and controller of a case (Tables 4.1-4.5 and eqs. 4.10-4.12)."""
    mass: float                      # kg at the start
    xdot_off: float                  # m/s, constant turn-off velocity (Table 4.4)
    adaptive: bool = False
    ball_centring: bool = True
    cd: float = 3.5
    area: float = 1.06
    thrust_along: float = 16.0       # N
    thrust_lateral: float = 4.0      # N
    isp: float = 200.0               # s
    x_max: float = 1.0e-3            # m
    x_min: float = -0.5e-3
    x_aft: float = -1.0e-3           # m, the aft deadband (fore thrusters)
    lateral_deadband: float = 1.0e-3
    lateral_return_s: float = 100.0
    wall: float = 10.0e-3            # m, proof mass to cavity wall
    gains: tuple = (3.0, 200.0, 100.0, 3000.0)     # K1N, K2N, K1R, K2R (Table 4.5)
    h_coast: float = 0.5
    h_thrust: float = 0.02
    sample_every: int = 3
    initial_drag: float = 60e-6      # m/s^2, the controller's first drag estimate
    x0_along: float = 0.95e-3        # m (Table 4.1)


@dataclass
class CaseInputs:
    """Gravity tables, Earth rotation, the epoch, the Sun and the space weather of a case."""
    epoch: Epoch
    gm: float
    radius: float
    degree: int
    order: int
    tables: tuple
    theta0: float
    omega: float
    sun: np.ndarray                  # (n, 4): t, unit vector
    weather: np.ndarray              # (n, 4): t, F10.7, F10.7 81-day, Kp


class WallContact(RuntimeError):
    """The proof mass reached the cavity wall: the case cannot continue."""


class DragFreeSimulation:
    """The proof mass and the outer satellite under DISCOS control from the initial state of Table 4.1.

    ``run(duration)`` advances by ``duration`` seconds and returns that span's records; the state,
    the controller and the mass carry over to the next call."""

    def __init__(self, inputs: CaseInputs, phys: Physical, r0, v0, compiled: bool = True):
        self.inputs, self.phys = inputs, phys
        self.fn = D.simulate_chunk if compiled else D.simulate_chunk.py_func
        self.par = self._parameters()
        r0, v0 = np.asarray(r0, float), np.asarray(v0, float)
        x = np.array([0.0, phys.x0_along, 0.0, 0.0, phys.xdot_off, 0.0])
        rel = np.empty(6)
        r_om, v_om = r0.copy(), v0.copy()
        for _ in range(3):                          # r_om = r_pm - eps: a fixed point in two passes
            D.inertial_relative(r_om, v_om, x, rel)
            r_om, v_om = r0 - rel[:3], v0 - rel[3:]
        self.y = np.concatenate([r0, v0, rel])
        self.ctl = np.zeros(D.N_CTL)
        self.ctl[D.C_MASS] = phys.mass
        self.ctl[D.C_D] = phys.initial_drag
        self.ctl[D.C_XD_OFF_PREV] = phys.xdot_off
        self.ctl[D.C_XD_OFF_CMD] = phys.xdot_off
        self.ctl[D.C_APEX] = phys.x0_along
        self.t = 0.0

    @property
    def mdot(self):
        return self.phys.thrust_along / (G0 * self.phys.isp)

    def _parameters(self):
        e, p = self.inputs, self.phys
        par = np.zeros(D.N_PAR)
        par[D.P_GM], par[D.P_RE], par[D.P_THETA0], par[D.P_OMEGA] = e.gm, e.radius, e.theta0, e.omega
        par[D.P_CDA] = p.cd * p.area
        par[D.P_F_AT], par[D.P_F_LAT] = p.thrust_along, p.thrust_lateral
        par[D.P_MDOT_AT] = p.thrust_along / (G0 * p.isp)
        par[D.P_MDOT_LAT] = p.thrust_lateral / (G0 * p.isp)
        par[D.P_XMAX], par[D.P_XMIN], par[D.P_XDOT_OFF] = p.x_max, p.x_min, p.xdot_off
        par[D.P_ADAPTIVE] = 1.0 if p.adaptive else 0.0
        par[D.P_H_COAST], par[D.P_H_THRUST], par[D.P_SAMPLE] = p.h_coast, p.h_thrust, p.sample_every
        par[D.P_BC] = 1.0 if p.ball_centring else 0.0
        par[D.P_K1N], par[D.P_K2N], par[D.P_K1R], par[D.P_K2R] = p.gains
        par[D.P_LAT_DB], par[D.P_LAT_RETURN], par[D.P_WALL] = p.lateral_deadband, p.lateral_return_s, p.wall
        j1, j2 = e.epoch.jd("UTC")
        par[D.P_JD0] = j1 + j2
        par[D.P_X_AFT] = p.x_aft
        par[D.P_ELL_A], par[D.P_ELL_F] = 6378137.0, 1.0 / 298.257223563
        return par

    def run(self, duration: float, record: bool = True, chunk: float = 1000.0, progress=None) -> dict:
        """Advance ``duration`` seconds; returns {"steps", "cycles", "lateral"} arrays for the span (steps
        only when ``record``) and the controller's totals at its end."""
        N, M = self.inputs.degree, self.inputs.order
        off, rec, ca = self.inputs.tables[:3]
        t_stop = self.t + float(duration)
        parts = {"steps": [], "cycles": [], "lateral": []}
        while self.t < t_stop - 1e-9 and self.ctl[D.C_STATUS] == D.STATUS_OK:
            t1 = min(self.t + chunk, t_stop)
            span = t1 - self.t
            n_steps = int(span / self.phys.h_thrust) + 200 if record else 1
            n_cyc = int(span / 2.0) + 50
            rec_out = np.empty((n_steps, len(D.REC_COLUMNS)))
            cyc_out = np.empty((n_cyc, len(D.CYCLE_COLUMNS)))
            lat_out = np.empty((int(span / self.phys.h_coast) + 10, len(D.LATERAL_COLUMNS)))
            counts = np.zeros(3)
            self.t = self.fn(self.t, t1, self.y, self.ctl, self.par, N, M, off, rec, ca, self.inputs.weather,
                             self.inputs.sun, record, rec_out, cyc_out, lat_out, counts)
            parts["steps"].append(rec_out[:int(counts[0])].copy())
            parts["cycles"].append(cyc_out[:int(counts[1])].copy())
            parts["lateral"].append(lat_out[:int(counts[2])].copy())
            if progress is not None:
                progress(self.t)
        out = {k: (np.concatenate(v) if v else np.empty((0, w))) for (k, v), w in
               zip(parts.items(), (len(D.REC_COLUMNS), len(D.CYCLE_COLUMNS), len(D.LATERAL_COLUMNS)))}
        out["status"] = int(self.ctl[D.C_STATUS])
        return out

    def totals(self) -> dict:
        c = self.ctl
        return {"mass_kg": float(c[D.C_MASS]), "fuel_kg": float(c[D.C_FUEL]), "thrust_time_s": float(c[D.C_THRUST_TIME]),
                "firings": int(c[D.C_FIRINGS]), "fore_firings": int(c[D.C_FIRINGS_FORE]),
                "radial_firings": int(c[D.C_FIRINGS_R]), "cross_firings": int(c[D.C_FIRINGS_N]),
                "lateral_thrust_time_s": float(c[D.C_LAT_TIME]), "t": float(self.t)}

    def status_message(self) -> str | None:
        s = int(self.ctl[D.C_STATUS])
        if s == D.STATUS_OK:
            return None
        x = np.empty(6)
        D.relative_rtn(self.y, x)
        where = (f"at t = {self.t:.2f} s ({self.t / 60:.1f} min): ball at R {x[0] * 1e3:+.3f}, T {x[1] * 1e3:+.3f}, "
                 f"N {x[2] * 1e3:+.3f} mm moving R {x[3] * 1e6:+.2f}, T {x[4] * 1e6:+.2f}, N {x[5] * 1e6:+.2f} um/s")
        if s == D.STATUS_WALL:
            ax = int(np.argmax(np.abs(x[:3])))
            name = ("radial", "along-track", "cross-track")[ax]
            why = {0: "the radial excursion was not held (ball-centring attitude law off or too weak, and the "
                      "radial thrusters could not stop it)",
                   1: "the along-track controller lost the limit cycle (thrust per unit mass "
                      f"{self.phys.thrust_along / self.ctl[D.C_MASS] * 1e6:.0f} um/s^2 against a drag estimate of "
                      f"{self.ctl[D.C_D] * 1e6:.1f} um/s^2, turn-off velocity {self.ctl[D.C_XD_OFF_CMD] * 1e3:+.3f} mm/s)",
                   2: "the cross-track excursion was not held (yaw law off or too weak, and the cross-track "
                      "thrusters could not stop it)"}[ax]
            return (f"the proof mass touched the cavity wall ({self.phys.wall * 1e3:.1f} mm margin) {where}; "
                    f"{name} excursion: {why}")
        if s == D.STATUS_DENSITY:
            return f"the outer satellite left the atmosphere model's range (below 90 km) {where}"
        return f"the simulation's record buffer overflowed {where}"


def orbit_period(gm, r0, v0):
    r = np.linalg.norm(r0)
    a = 1.0 / (2.0 / r - float(np.dot(v0, v0)) / gm)
    return 2.0 * math.pi * math.sqrt(a ** 3 / gm)


def orbit_results(cycles, lateral, t0, t1, mdot) -> dict:
    """Table 4.6/4.7 rows for the along-track firings that start within [t0, t1)."""
    c = cycles[(cycles[:, 0] >= t0) & (cycles[:, 0] < t1)]
    lat = lateral[(lateral[:, 0] >= t0) & (lateral[:, 0] < t1)] if lateral.size else lateral
    if c.shape[0] == 0:
        return {"firings": 0}
    thrust = c[:, 2]
    coast = c[:, 1][1:] if c.shape[0] > 1 else c[:, 1]          # the first coast starts from Table 4.1's state
    return {
        "firings": int(c.shape[0]),
        "imparted_velocity_mm_s": float(np.mean(c[:, 6]) * 1e3),
        "imparted_velocity_range_mm_s": [float(c[:, 6].min() * 1e3), float(c[:, 6].max() * 1e3)],
        "max_thrust_ms": float(thrust.max() * 1e3), "min_thrust_ms": float(thrust.min() * 1e3),
        "max_coast_s": float(coast.max()), "min_coast_s": float(coast.min()),
        "coast_spread_s": float(coast.max() - coast.min()), "coast_std_s": float(np.std(coast)),
        "total_thrust_s": float(thrust.sum()), "fuel_kg": float(thrust.sum() * mdot),
        "max_drag_estimate_um_s2": float(c[:, 3].max() * 1e6), "min_drag_estimate_um_s2": float(c[:, 3].min() * 1e6),
        "coast_apex_mean_mm": float(np.mean(c[:, 7]) * 1e3),
        "coast_apex_range_mm": [float(c[:, 7].min() * 1e3), float(c[:, 7].max() * 1e3)],
        "radial_firings": int(np.sum(lat[:, 1] == 0)) if lat.size else 0,
        "cross_firings": int(np.sum(lat[:, 1] == 2)) if lat.size else 0,
    }


def weather_table(act, span_s: float) -> np.ndarray:
    """Rows (t, F10.7, F10.7 81-day mean, Kp) every 3 h over [0, span]: the CelesTrak history as the
    Jacchia-Roberts model reads it (F10.7 of the previous day, Kp 3 h earlier), or the fixed values."""
    if isinstance(act.weather, dict):
        w = act.weather
        return np.array([[0.0, w["f107"], w["f107a"], kp_from_ap(w["ap"])]])
    sw = celestrak_space_weather()
    mjd0 = float(act.epoch.mjd("UTC"))
    first = math.floor(mjd0 * 8.0) / 8.0                    # the 3-hour boundary at or before the epoch
    rows = []
    k = 0
    while True:
        mjd = first + k / 8.0
        t = (mjd - mjd0) * 86400.0
        f107, f107a, _ = sw.at(mjd)
        rows.append([t, f107, f107a, sw.kp_at(mjd - 0.125)])
        if t > span_s:
            break
        k += 1
    return np.array(rows)


def sun_table(act, span_s: float) -> np.ndarray:
    """Rows (t, unit vector to the Sun, GCRF) from DE421, daily over the span (one row for a day or less)."""
    eph = DE421Ephemeris(act.epoch)
    ts = [0.0] if span_s <= 86400.0 else list(np.arange(0.0, span_s + 86400.0, 86400.0))
    rows = []
    for t in ts:
        s = eph.sun(float(t))
        rows.append([t, *(s / np.linalg.norm(s))])
    return np.array(rows)
