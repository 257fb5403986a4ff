"""The calibration methods of seed 001 section 3, one API (``run.run_method(name, scenario)``) returning a
:class:`MethodResult` with, per burn, the dv (RTN) with its sigma and its error against the truth,
and the orbit error around the burns.

* ``telemetry``: Tsiolkovsky from the tank telemetry's fuel use, the nominal Isp, the thrusters'
  offset angle and the performance scale factor f (the running mean of earlier precise calibrations);
* ``operational``: sequential least squares on GPS navigation solutions over an arc (6 h) centred on
  the burn, the burn a constant RTN acceleration over its commanded time (ODEM style);
* ``precise``: reduced-dynamic batch least squares on GPS code and phase over the day, empirical
  accelerations reorganised around the burns, each burn a constant RTN acceleration;
* ``no-calibration``: the same reduced-dynamic batch with no burn modelled and the empirical
  accelerations at a POD analyst's a-priori sigma -- what calibration is measured against;
* ``precise-ekf``: the extended Kalman filter with RTS smoother on the same code and phase.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from measurements.container import Measurements
from measurements.geometry import slr_range
from measurements.gps import rotate_to_gcrf
from measurements.registry import NAV_KINDS
from measurements.slr import load_stations
from models.constants import G0
from models.forces import EmpiricalAcceleration, FiniteBurn
from models.frames import make_rotation, to_rtn

from od.estimation import (BatchLeastSquares, ExtendedKalmanFilter, FilterDiverged, Problem,
                           SequentialLeastSquares, Unobservable)

from ..jobs import ParameterSetting, apply_parameter_settings, make_force_model
from .scenario import Scenario

#: a burn's calibration is flagged degraded when its dv sigma exceeds this fraction of its dv
DEGRADED_RELATIVE_SIGMA = 0.10
#: ... or when no tracking falls within this many seconds of the burn
DEGRADED_DATA_WINDOW = 900.0
#: the orbit error "around the burn": this many seconds either side of its middle
ORBIT_WINDOW = 7200.0


def tsiolkovsky_dv(thrust, isp, mass, duration, scale=1.0, offset_deg=0.0):
    """Telemetry dv: f Isp g0 cos(theta) ln(M0 / (M0 - mdot dt)) (seed 001, eq. 1).

    The paper prints the scale factor f inside the logarithm, where a factor of 0.97 would
    dominate the ~1e-5 mass ratio (giving -21 m/s for a 1 cm/s burn); as a thruster
    efficiency it multiplies dv, which is how it is applied here.  ``offset_deg``: the
    thrust vector's angle to the x axis (GRACE: 9.1 deg per orbit-trim thruster).
    """
    mdot = thrust / (isp * G0)
    return telemetry_dv(mdot * duration, isp, mass, scale, offset_deg)


def telemetry_dv(fuel, isp, mass, scale=1.0, offset_deg=0.0):
    """Eq. 1 with the fuel used (mdot dt, from the tank pressure and temperature) given directly."""
    return scale * isp * G0 * math.cos(math.radians(offset_deg)) * math.log(mass / (mass - fuel))


def intervals_around(t0, t1, step, windows, min_len=None):
    """Uniform intervals of ``step`` s over [t0, t1], reorganised so that none straddles the start or
    end of a window (a burn): each window gets an interval of its own and leftovers shorter than
    ``min_len`` (half a step) join a neighbour that is not a window."""
    min_len = 0.5 * step if min_len is None else min_len
    marks = {float(x) for w in windows for x in w}
    edges = sorted(set(np.arange(t0, t1, step).tolist() + [t1]) | marks)
    inside = [lambda a, b, w=w: a >= w[0] - 1e-9 and b <= w[1] + 1e-9 for w in windows]
    keep = [edges[0]]
    for e in edges[1:]:
        if e in marks or keep[-1] in marks or e - keep[-1] >= min_len or e == edges[-1]:
            keep.append(e)
    out = []
    for a, b in zip(keep[:-1], keep[1:]):
        is_window = any(f(a, b) for f in inside)
        prev_window = bool(out) and any(f(*out[-1]) for f in inside)
        if out and b - a < min_len and not is_window and not prev_window and a not in marks:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def empirical_intervals(t0, t1, step, burn_start, burn_end, min_len=None):
    """:func:`intervals_around` one burn."""
    return intervals_around(t0, t1, step, [(burn_start, burn_end)], min_len)


@dataclass
class MethodResult:
    """What a calibration method gives: per burn its dv and how good it is, and the orbit."""
    method: str
    converged: bool
    message: str = ""
    wall_s: float = 0.0
    burns: list = field(default_factory=list)      #: per burn: see :func:`burn_entry`
    orbit: dict | None = None                      #: orbit error against the truth (RTN)
    slr: dict | None = None
    residuals: dict | None = None
    extra: dict = field(default_factory=dict)      #: series for figures, not written to the report
    details: dict = field(default_factory=dict)

    @property
    def degraded(self):
        return (not self.converged) or any(b.get("degraded") for b in self.burns)

    def as_dict(self):
        return {"method": self.method, "converged": self.converged, "degraded": self.degraded,
                "message": self.message, "wall_s": self.wall_s, "burns": self.burns, "orbit": self.orbit,
                "slr": self.slr, "residuals": self.residuals, **self.details}


def dv_magnitude(dv_rtn, cov_rtn):
    """(|dv|, its sigma): the covariance projected on the dv's direction."""
    mag = float(np.linalg.norm(dv_rtn))
    u = np.asarray(dv_rtn, float) / mag if mag > 0 else np.zeros(3)
    return mag, float(np.sqrt(max(u @ np.asarray(cov_rtn, float) @ u, 0.0)))


def burn_entry(name, dv_rtn, cov_rtn, truth, telemetry_dv=None, degraded_reason=""):
    """One burn's calibration: dv (RTN, magnitude) with sigmas, its error against the truth and, as
    seed 001 must report it, relative to the telemetry value."""
    dv_rtn = np.asarray(dv_rtn, float)
    cov = np.asarray(cov_rtn, float)
    mag, sig_mag = dv_magnitude(dv_rtn, cov)
    reason = degraded_reason
    if not reason and mag > 0 and sig_mag > DEGRADED_RELATIVE_SIGMA * mag:
        reason = f"dv sigma {100 * sig_mag / mag:.1f} % of the dv (above {100 * DEGRADED_RELATIVE_SIGMA:.0f} %)"
    return {"name": name, "dv_cm_s": 100 * mag, "sigma_cm_s": 100 * sig_mag,
            "dv_rtn_cm_s": (100 * dv_rtn).tolist(), "sigma_rtn_cm_s": (100 * np.sqrt(np.clip(np.diag(cov), 0, None))).tolist(),
            "true_dv_cm_s": 100 * truth.dv, "true_dv_rtn_cm_s": (100 * truth.dv_rtn).tolist(),
            "error_percent": 100 * (mag - truth.dv) / truth.dv,
            "vector_error_cm_s": float(100 * np.linalg.norm(dv_rtn - truth.dv_rtn)),
            "relative_to_telemetry_percent": (100 * (mag - telemetry_dv) / telemetry_dv
                                               if telemetry_dv else None),
            "degraded": bool(reason), "degraded_reason": reason}


# ------------------------------------------------------------------------------------------- telemetry

def telemetry_values(sc: Scenario):
    """Per burn (dv, sigma) from the telemetry: the fuel the tank reports, the a-priori mass less the
    fuel of the earlier burns, the nominal Isp and offset, and the scale factor f."""
    case = sc.case
    prev = case.errors.get("efficiency_sigma", 0.0)
    sig_f = 0.02 if prev == 0 else prev                 # the scatter of f, without earlier calibrations to say
    out = []
    mass = sc.mass0_apriori
    for b in sc.burns:
        dv = telemetry_dv(b.fuel_telemetry, case.isp, mass, case.telemetry_scale, case.offset_deg)
        rel = math.hypot(sig_f, case.errors.get("mass_flow", 0.0))
        out.append((dv, rel * dv))
        mass -= b.fuel_telemetry
    return out


def telemetry(sc: Scenario, progress=lambda *a: None) -> MethodResult:
    t0 = time.perf_counter()
    entries = []
    for (dv, sig), b, plan in zip(telemetry_values(sc), sc.burns, sc.case.burns):
        cov = np.outer(plan.direction, plan.direction) * sig ** 2
        entries.append(burn_entry(b.name, plan.direction * dv, cov, b, dv))
        entries[-1]["degraded"], entries[-1]["degraded_reason"] = False, ""   # a prediction, not an estimate
    res = MethodResult("telemetry", True, wall_s=time.perf_counter() - t0, burns=entries,
                       details={"scale_factor": sc.case.telemetry_scale, "isp_s": sc.case.isp,
                                "offset_deg": sc.case.offset_deg})
    progress("telemetry: " + "; ".join(f"{e['name']} {e['dv_cm_s']:.4f} cm/s ({e['error_percent']:+.2f} %)"
                                       for e in entries))
    return res


# ------------------------------------------------------------------------------------------- shared

def _orbit_error(traj, sc: Scenario, t0=0.0, t1=None, offset=0.0):
    """RMS RTN of estimate - truth over [t0, t1] and within ORBIT_WINDOW of each burn (``offset``: the
    trajectory's own time origin in case time, for arcs that start later than the case epoch)."""
    t1 = sc.case.duration if t1 is None else t1
    ts = np.arange(t0, t1 + 1e-9, 30.0)
    xt = sc.truth.state(ts)
    d = to_rtn(xt[:, :3], xt[:, 3:], traj.state(ts - offset)[:, :3] - xt[:, :3])
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    out = {"rms_rtn_m": rms.tolist(), "rms_3d_m": float(np.linalg.norm(rms)), "max_along_m": float(np.abs(d[:, 1]).max())}
    windows = []
    for b in sc.burns:
        k = np.abs(ts - 0.5 * (b.start + b.end)) < ORBIT_WINDOW
        if k.any():
            w = np.sqrt(np.mean(d[k] ** 2, axis=0))
            windows.append({"name": b.name, "rms_rtn_m": w.tolist(), "rms_3d_m": float(np.linalg.norm(w))})
    out["around_burns"] = windows
    return out, {"t": ts, "d_rtn": d}


def _slr(traj, sc: Scenario):
    """SLR residuals (not used in any fit): all, and above 35 deg within 2 h of each burn (Table 1)."""
    slr = sc.measurements.select(kind="slr_range")
    if not len(slr):
        return {"n": 0, "rms_all_m": float("nan"), "window_n": 0, "rms_window_m": float("nan")}, {}
    stations = load_stations()
    res = np.empty(len(slr))
    elev = np.empty(len(slr))
    for st in dict.fromkeys(slr.other):
        k = slr.other == st
        out = slr_range(traj, stations[st], sc.rotation, slr.t[k])
        res[k] = slr.value[k] - out["value"]
        elev[k] = np.degrees(out["elevation"])
    window = np.zeros(len(slr), bool)
    for b in sc.burns:
        window |= (np.abs(slr.t - 0.5 * (b.start + b.end)) < 7200.0) & (elev > 35.0)
    return ({"n": int(len(slr)), "rms_all_m": float(np.sqrt(np.mean(res ** 2))), "window_n": int(window.sum()),
             "rms_window_m": float(np.sqrt(np.mean(res[window] ** 2))) if window.any() else float("nan")},
            {"slr_t": slr.t, "slr_res": res})


def weighted(sc: Scenario, kinds=("gps_code", "gps_phase")):
    """The GPS data with the weights the estimation table gives (``sigma_code``, ``sigma_phase``: an
    analyst's allowance for the product and antenna errors), else the data's own sigmas."""
    est = sc.case.est
    m = sc.measurements.subset(np.isin(sc.measurements.kind, kinds))
    sig = m.sigma.copy()
    for kind, key in (("gps_code", "sigma_code"), ("gps_phase", "sigma_phase")):
        if key in est:
            sig[m.kind == kind] = float(est[key])
    return m.rebased(0.0, sig)


def _data_gap_reason(sc: Scenario, burn, kinds):
    m = sc.measurements
    t = m.t[np.isin(m.kind, kinds)]
    before = np.any((t <= burn.start) & (t > burn.start - DEGRADED_DATA_WINDOW))
    after = np.any((t >= burn.end) & (t < burn.end + DEGRADED_DATA_WINDOW))
    if before and after:
        return ""
    side = "before and after" if not (before or after) else ("before" if not before else "after")
    return f"no tracking within {DEGRADED_DATA_WINDOW / 60:.0f} min {side} the burn"


def capped_field(sc: Scenario, degree: int) -> dict:
    """The estimation force-model table with its gravity field cut to ``degree`` (an operational or
    short-arc field)."""
    fm = dict(sc.force_table)
    fm["degree"], fm["order"] = min(degree, fm.get("degree", degree)), min(degree, fm.get("order", degree))
    return fm


def _estimation_burns(sc: Scenario, dv_tel, sigma, names=None, offset=0.0):
    """The estimators' burns: constant RTN accelerations over the commanded times, a-priori telemetry
    (``offset``: the time origin of an arc that starts later than the case epoch)."""
    comps = []
    for plan, (dv, _) in zip(sc.case.burns, dv_tel):
        if names is not None and plan.name not in names:
            continue
        b = FiniteBurn(plan.start - offset, plan.end - offset, mode="dv", dv=tuple(plan.direction * dv), frame="RTN",
                       name=plan.name, estimated=True)
        for p in b.parameters:
            p.sigma = sigma
        comps.append(b)
    return comps


def bootstrap_state(sc: Scenario, progress=lambda *a: None):
    """The epoch state from a fit of up to 3 hours of GPS data before the first burn (the a-priori
    state may be kilometres off along track after a day; Gauss-Newton over the day would not
    converge from it).  Returns the a-priori itself when there is too little data before the burn."""
    case, est = sc.case, sc.case.est
    x0_apriori = case.truth_sat.x0 + np.asarray(est.get("x0_error", [20, -15, 10, 0.02, -0.015, 0.01]), float)
    t0 = time.perf_counter()
    t_cut = min(3 * 3600.0, case.burns[0].start) if case.burns else 3 * 3600.0
    gps = weighted(sc)
    short = gps.subset(gps.t <= t_cut)
    if len(short) < 200:
        progress("bootstrap: too little GPS data before the first burn; starting from the a-priori state")
        return x0_apriori
    model = make_force_model(sc.force_table, {}, case.epoch, case.satellite(x0_apriori, sc.mass0_apriori), case.path,
                             rotation=sc.rotation)
    for p in model.parameters():
        p.estimated = False
    problem = Problem(model, x0_apriori, short, gps=sc.gps, kinds=("gps_code", "gps_phase"),
                      sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=float(short.t.max()) + 1.0)
    x0 = BatchLeastSquares(problem).solve().values[:6]
    sc.timing["bootstrap_s"] = time.perf_counter() - t0
    progress(f"bootstrap: {t_cut / 3600:.1f} h state fit in {sc.timing['bootstrap_s']:.1f} s, "
             f"{np.linalg.norm(x0[:3] - case.truth_sat.x0[:3]):.2f} m from the truth epoch position")
    return x0


# ------------------------------------------------------------------------------------------- precise

def reduced_dynamic(sc: Scenario, x0, with_burns=True, label="precise", progress=lambda *a: None):
    """The day's reduced-dynamic batch: with the burns calibrated (intervals reorganised around
    them, a-priori sigma of the estimation table), or with no burn modelled (uniform intervals,
    the baseline's a-priori sigma)."""
    case, est = sc.case, sc.case.est
    t0 = time.perf_counter()
    if with_burns:
        step = float(est.get("empirical_interval_min", 15.0)) * 60.0
        sigma = float(est.get("empirical_sigma", 5e-9))
        ivals = intervals_around(0.0, case.duration + 1.0, step, [(b.start, b.end) for b in case.burns])
    else:
        step = float(case.baseline.get("empirical_interval_min", est.get("empirical_interval_min", 15.0))) * 60.0
        sigma = float(case.baseline.get("empirical_sigma", 2e-9))
        ivals = intervals_around(0.0, case.duration + 1.0, step, [])
    # the baseline keeps every row unless told otherwise: editing would reject the very data the
    # unmodelled burn disturbs (the residuals of seed 001 Fig. 3a)
    edit = float(est.get("edit_sigma", 5.0)) if with_burns else float(case.baseline.get("edit_sigma", math.inf))
    dv_tel = telemetry_values(sc)
    extra = [EmpiricalAcceleration(ivals, sigma=sigma, estimated=True)]
    if with_burns:
        extra += _estimation_burns(sc, dv_tel, case.dv.sigma)
    model = make_force_model(sc.force_table, {}, case.epoch, case.satellite(x0, sc.mass0_apriori), case.path,
                             extra=extra, rotation=sc.rotation)
    apply_parameter_settings(model, {"drag.Cd": case.cd, "srp.Cr": case.cr}, case.path)
    problem = Problem(model, x0, weighted(sc), gps=sc.gps, kinds=("gps_code", "gps_phase"),
                      sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=case.duration)
    bls = BatchLeastSquares(problem, edit_sigma=edit,
                            max_iterations=int(est.get("max_iterations", 10)),
                            progress=lambda row: progress(f"  {label}: iteration {row['iteration']}: weighted RMS "
                                                          f"{row['weighted_rms']:.3f}, edited {row['edited']}, "
                                                          f"{row['wall_s']:.1f} s"))
    try:
        sol = bls.solve()
        if with_burns:
            sol = _gap_allowance(sol, problem, ivals, sigma, bls, progress, label)
    except Unobservable as exc:
        return MethodResult(label, False, f"unobservable: {exc}", wall_s=time.perf_counter() - t0)
    entries = []
    if with_burns:
        for plan, truth, (dvt, _) in zip(case.burns, sc.burns, dv_tel):
            idx = [sol.index(f"{plan.name}.dv{i}") for i in range(3)]
            dv = sol.values[idx]
            cov = sol.covariance[np.ix_(idx, idx)]
            entries.append(burn_entry(plan.name, dv, cov, truth, dvt, _data_gap_reason(sc, plan, ("gps_phase",))))
    orbit, series = _orbit_error(sol.trajectory, sc)
    slr, slr_series = _slr(sol.trajectory, sc)
    n_emp = sum(1 for n in sol.names if n.endswith("].T"))
    series.update(slr_series, emp_T=np.array([sol.value(f"emp[{k}].T") for k in range(n_emp)]), intervals=ivals)
    res = MethodResult(label, sol.converged, sol.message, time.perf_counter() - t0, entries, orbit, slr,
                       sol.statistics(), extra={"solution": sol, **series},
                       details={"iterations": len(sol.iterations), "empirical_sigma": sigma,
                                "empirical_interval_s": step, "cd": sol.value("drag.Cd") if "drag.Cd" in sol.names
                                else None})
    progress(f"{label}: {'converged' if sol.converged else sol.message} in {res.wall_s:.1f} s; 3D orbit RMS "
             f"{orbit['rms_3d_m'] * 100:.2f} cm; SLR RMS {slr['rms_all_m'] * 100:.2f} cm"
             + "".join(f"; {e['name']} {e['error_percent']:+.3f} %" for e in entries))
    return res


def _gap_allowance(sol, problem, ivals, sigma, bls, progress, label):
    """Empirical intervals without data hold only their a-priori, which is sized for intervals the
    data constrain; across a gap the dynamics are really only as good as the accelerations the data
    needed elsewhere.  When there are such intervals, their a-priori becomes the RMS (per RTN
    component) of the accelerations fitted where there is data, and the batch is solved again with
    the original a-priori values, so the covariance of burns in a gap carries the gap."""
    t = np.unique(problem.measurements.t)
    empty = [k for k, (a, b) in enumerate(ivals) if not np.any((t >= a) & (t < b))]
    if not empty:
        return sol
    full = [k for k in range(len(ivals)) if k not in empty]
    acc = np.array([[sol.value(f"emp[{k}].{c}") for c in "RTN"] for k in full])
    rms = np.maximum(np.sqrt(np.mean(acc ** 2, axis=0)), sigma)
    by_name = {p.name: p for p in problem.model.parameters()}
    for k in empty:
        for j, c in enumerate("RTN"):
            by_name[f"emp[{k}].{c}"].sigma = float(rms[j])
    pb = Problem(problem.model, sol.cartesian_state, problem.measurements, gps=problem.gps,
                 kinds=("gps_code", "gps_phase"), sigma_x0=problem.sigma_x0, t_end=problem.t_end)
    first = dict(zip(problem.names, problem.apriori))
    pb.apriori = np.array([first.get(n, a) for n, a in zip(pb.names, pb.apriori)])
    progress(f"  {label}: {len(empty)} empirical intervals without data: a-priori "
             f"{', '.join(f'{x * 1e9:.0f}' for x in rms)} nm/s^2 (R, T, N) there, solved again")
    again = BatchLeastSquares(pb, edit_sigma=bls.edit_sigma, max_iterations=bls.max_iter, progress=bls.progress)
    return again.solve()


def precise(sc: Scenario, x0=None, progress=lambda *a: None) -> MethodResult:
    x0 = bootstrap_state(sc, progress) if x0 is None else x0
    return reduced_dynamic(sc, x0, True, "precise", progress)


def no_calibration(sc: Scenario, x0=None, progress=lambda *a: None) -> MethodResult:
    x0 = bootstrap_state(sc, progress) if x0 is None else x0
    return reduced_dynamic(sc, x0, False, "no-calibration", progress)


# ------------------------------------------------------------------------------------------- operational

def operational(sc: Scenario, progress=lambda *a: None) -> MethodResult:
    """Per burn: sequential least squares on the navigation fixes of an arc centred on the burn,
    updated every ``update_h`` (2 h) with an operational gravity field (``degree``, 40); the burns
    inside the arc estimated as constant RTN accelerations."""
    case = sc.case
    op = case.operational
    half = 0.5 * float(op.get("arc_h", 6.0)) * 3600.0
    dv_tel = telemetry_values(sc)
    t_start = time.perf_counter()
    entries, orbits, converged, messages = [], [], True, []
    nav = sc.measurements.select(kind=[k for k in NAV_KINDS if k in set(sc.measurements.kind)])
    if not len(nav):
        return MethodResult("operational", False, "no GPS navigation solutions in the data (tracking.gps_nav)")
    for plan, truth, (dvt, _) in zip(case.burns, sc.burns, dv_tel):
        mid = 0.5 * (plan.start + plan.end)
        k = (nav.t >= mid - half) & (nav.t <= mid + half)
        if k.sum() < 30:
            entries.append(_not_calibrated(plan, truth, "fewer than 10 navigation fixes in the arc"))
            converged = False
            messages.append(f"{plan.name}: no navigation data in the arc")
            continue
        ta, tb = float(nav.t[k].min()), float(nav.t[k].max())      # the arc starts on its first fix
        if not (ta < plan.start and plan.end < tb):
            entries.append(_not_calibrated(plan, truth, "no navigation fixes on both sides of the burn"))
            messages.append(f"{plan.name}: no navigation data on both sides of the burn")
            continue
        sub = nav.subset(k)
        arc = sub.rebased(ta, np.full(len(sub), float(op.get("sigma_position", sub.sigma[0]))))
        rot = make_rotation("iau2006", arc.epoch)
        x0 = _state_from_fixes(arc, rot)
        inside = [b.name for b in case.burns if b.end > ta and b.start < tb]
        burns = _estimation_burns(sc, dv_tel, float(op.get("dv_sigma", 0.01)), inside, offset=ta)
        # an operational field: ODEM-class, not the POD's
        model = make_force_model(capped_field(sc, int(op.get("degree", 40))), {}, arc.epoch,
                                 case.satellite(x0, sc.mass0_apriori), case.path, extra=burns, rotation=rot)
        apply_parameter_settings(model, {"drag.Cd": case.cd, "srp.Cr": ParameterSetting(case.cr.value)}, case.path)
        sls = SequentialLeastSquares(model, x0, problem_kw={"kinds": NAV_KINDS, "sigma_x0": (1e3,) * 3 + (1.0,) * 3,
                                                            "t_end": tb - ta}, max_iterations=10)
        try:
            sol = None
            block_s = float(op.get("update_h", 2.0)) * 3600.0
            hours = np.arange(0.0, tb - ta, block_s)
            for j, h0 in enumerate(hours):
                h1 = h0 + block_s if j < len(hours) - 1 else np.inf
                block = arc.subset((arc.t >= h0) & (arc.t < h1))
                if len(block):
                    sol = sls.update(block)
        except Unobservable as exc:
            converged = False
            messages.append(f"{plan.name}: unobservable: {exc}")
            continue
        converged &= sol.converged
        if not sol.converged:
            messages.append(f"{plan.name}: {sol.message}")
        idx = [sol.index(f"{plan.name}.dv{i}") for i in range(3)]
        entries.append(burn_entry(plan.name, sol.values[idx], sol.covariance[np.ix_(idx, idx)], truth, dvt,
                                  _data_gap_reason(sc, plan, NAV_KINDS)))
        orbit, _ = _orbit_error(sol.trajectory, sc, ta, tb, offset=ta)
        orbits.append({"name": plan.name, "arc_s": [ta, tb], **orbit})
    res = MethodResult("operational", converged, "; ".join(messages), time.perf_counter() - t_start, entries,
                       {"arcs": orbits}, details={"arc_h": 2 * half / 3600.0})
    progress("operational: " + "; ".join(f"{e['name']} {e['dv_cm_s']:.4f} cm/s ({e['error_percent']:+.2f} %)"
                                         for e in entries) + f" in {res.wall_s:.1f} s")
    return res


def _not_calibrated(plan, truth, reason):
    """The entry of a burn a method could not calibrate: no dv, flagged degraded with the reason."""
    return {"name": plan.name, "dv_cm_s": float("nan"), "sigma_cm_s": float("nan"), "degraded": True,
            "degraded_reason": reason, "error_percent": float("nan"), "true_dv_cm_s": 100 * truth.dv}


def _state_from_fixes(arc: Measurements, rotation):
    """An a-priori GCRF state at t = 0 from the first ten minutes of navigation fixes (a cubic per axis)."""
    t = np.unique(arc.t)[:21]
    pos = np.empty((t.size, 3))
    for j, kind in enumerate(("nav_x", "nav_y", "nav_z")):
        for i, ti in enumerate(t):
            pos[i, j] = arc.value[(arc.t == ti) & (arc.kind == kind)][0]
    r = rotate_to_gcrf(rotation, t, pos)
    c = np.polynomial.polynomial.polyfit(t, r, 3)           # the arc starts on its first fix: t[0] = 0
    return np.concatenate([c[0], c[1]])


# ------------------------------------------------------------------------------------------- EKF

def precise_ekf(sc: Scenario, x0=None, progress=lambda *a: None) -> MethodResult:
    """The extended Kalman filter with RTS smoother on code and phase: DMC empirical accelerations."""
    case, est = sc.case, sc.case.est
    x0 = bootstrap_state(sc, progress) if x0 is None else x0
    t0 = time.perf_counter()
    dv_tel = telemetry_values(sc)
    dmc = EmpiricalAcceleration([(0.0, case.duration + 1.0)], estimated=True,
                                sigma=float(est.get("empirical_sigma", 5e-9)))
    model = make_force_model(sc.force_table, {}, case.epoch, case.satellite(x0, sc.mass0_apriori), case.path,
                             extra=[dmc] + _estimation_burns(sc, dv_tel, case.dv.sigma), rotation=sc.rotation)
    apply_parameter_settings(model, {"drag.Cd": case.cd, "srp.Cr": ParameterSetting(case.cr.value)}, case.path)
    problem = Problem(model, x0, weighted(sc), gps=sc.gps, kinds=("gps_code", "gps_phase"),
                      sigma_x0=(10.0, 10.0, 10.0, 0.01, 0.01, 0.01), ambiguity_sigma=10.0)
    try:
        ekf = ExtendedKalmanFilter(problem, sigma_dmc=float(est.get("empirical_sigma", 5e-9)),
                                   tau=float(est.get("empirical_interval_min", 15.0)) * 60.0).run()
    except FilterDiverged as exc:
        return MethodResult("precise-ekf", False, str(exc), time.perf_counter() - t0)
    te = ekf.epoch_times
    xt = sc.truth.state(te)
    d = to_rtn(xt[:, :3], xt[:, 3:], ekf.epoch_states[:, :3] - xt[:, :3])
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    fp = ekf.final_parameters
    entries = []
    for plan, truth, (dvt, _) in zip(case.burns, sc.burns, dv_tel):
        idx = [ekf.index(f"{plan.name}.dv{i}") for i in range(3)]
        dv = np.array([fp[f"{plan.name}.dv{i}"] for i in range(3)])
        entries.append(burn_entry(plan.name, dv, ekf.covariance[np.ix_(idx, idx)], truth, dvt,
                                  _data_gap_reason(sc, plan, ("gps_phase",))))
    wall = time.perf_counter() - t0
    res = MethodResult("precise-ekf", ekf.converged, ekf.message, wall, entries,
                       {"rms_rtn_m": rms.tolist(), "rms_3d_m": float(np.linalg.norm(rms))}, None, ekf.statistics(),
                       extra={"solution": ekf},
                       details={"epochs": int(len(te)), "edited": int(ekf.edited.sum()),
                                "nis_median": float(np.nanmedian(ekf.nis)),
                                "measurements_per_s": float(len(ekf.kinds) / wall)})
    progress(f"precise-ekf: {len(te)} epochs in {wall:.1f} s, {res.details['edited']} rows edited; 3D orbit RMS "
             f"{res.orbit['rms_3d_m'] * 100:.2f} cm" + "".join(f"; {e['name']} {e['error_percent']:+.3f} %"
                                                              for e in entries))
    return res
