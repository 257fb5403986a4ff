"""The formation stage: Tables 1-2 and the correction burn, the separation and drift stop, the mean
semi-major axes and the TLE-based pointing, the station-keeping planner, and the full-force-model
drift cycles (the job's cases, one task each, side by side); ``report.json``, ``report.md`` and the
figures."""
from __future__ import annotations

import math
import time

import numpy as np

from models.constants import GM_EARTH
from models.elements import kepler_to_cartesian
from models.ephemeris import make_ephemeris
from models.frames import IAU2006Rotation
from models.propagation import Propagator
from models.time import Epoch

from od.estimation.tlefit import fit_trajectory

from ..study import Report, Task
from models.files import write_json
from . import analytics as fm
from .figures import formation_figures

__all__ = ["formation_stage", "EPOCH", "model_factory"]

EPOCH = Epoch("2002-03-17T09:21:00")      # GRACE launch day
CYCLE_EPOCH = Epoch("2002-04-15T00:00:00")
PAPER = "Kirschner, Montenbruck, Bettadpur: Flight dynamics aspects of the GRACE formation flying"


def model_factory(degree=30, epoch=EPOCH):
    """A function that makes a fresh force model of one GRACE spacecraft (GGM05S to ``degree``, Sun,
    Moon, Harris-Priester drag, SRP), the frames shared."""
    table = {"gravity": "GGM05S", "degree": degree, "atmosphere": "harris-priester"}
    rot, eph = IAU2006Rotation(epoch), make_ephemeris("de421", epoch)
    return lambda: fm.grace_model(table, epoch, rotation=rot, ephemeris=eph)


def _run_cycle(case, progress=None):
    """One drift cycle (a task): the full-force-model cycle of the case's density and DB model."""
    return fm.drift_cycle_simulation(CYCLE_EPOCH, days=float(case["days"]), density_scale=float(case["density_scale"]),
                                     pitch_following=case["db_model"] == "pitch2",
                                     passes=3 if case.get("fill_box", True) else 1,
                                     progress=(lambda text: None) if progress is not None else None)


def _tables(report, say, isp):
    report["table1_pitch_deg"] = {"computed": fm.table1(), "paper": {300: [0.43, 0.73, 1.16, 2.15],
                                                                     500: [0.42, 0.71, 1.12, 2.08]}}
    lo, hi = fm.db_range_percent()
    report["table1_db_range_percent"] = {"computed": [lo, hi], "paper": [0.14, 0.32],
                                         "model": "DB/B = c pitch^2, c from 0.32 % at 270 km / 500 km"}
    dmax, tcyc = fm.table2_prediction()
    report["table2_prediction"] = {"da_max_m": dmax, "t_cyc_days": tcyc, "width_km": 100,
                                   "paper": {"da_max_m": 15.3, "t_cyc_days": 185}}
    dv, fuel, dur = fm.correction_burn(15.5, 6878e3, 450.0, 0.08, isp=isp)
    implied = dv / (fm.G0 * math.log(450.0 / (450.0 - 6.6e-3)))          # the Isp behind the paper's 6.6 g
    report["correction_burn"] = {"dv_cm_s": dv * 100, "fuel_g": fuel * 1e3, "duration_s": dur, "isp_s": isp,
                                 "paper": {"dv_cm_s": 0.86, "fuel_g": 6.6, "duration_s": 50},
                                 "paper_fuel_implies_isp_s": implied}
    say(f"Table 1 and 2 reproduced: da_max {dmax:.1f} m, t_cyc {tcyc:.0f} d; correction burn {dv * 100:.2f} cm/s")


def _stop_history(history):
    return [{"plan": h["plan"], "separation_m": h["separation_m"], "drift_per_orbit_m": h["drift_per_orbit_m"]}
            for h in history]


def _separation(report, say):
    make = model_factory(20)
    x_stage = kepler_to_cartesian([6878137.0, 0.0005, np.radians(89.0), 0.3, 0.0, 0.0], GM_EARTH)
    sep = fm.separation_study(make, x_stage, days=4.0)
    da0 = -sep["drift_per_orbit_m"] / (3 * np.pi)
    x1, x2 = fm.separation_states(x_stage)
    stop = fm.drift_stop(make, x1, x2, da0, 220e3, 3.5 * 86400.0)
    report["separation"] = {k: sep[k] for k in ("drift_per_orbit_m", "time_to_target_days", "overtake_min",
                                                "first_peak_min", "first_peak_m")}
    report["separation"]["paper"] = {"drift_per_orbit_m": "~5000 (10 km/orbit halved by the pitch)",
                                     "time_to_target_days": "3-4", "distance": "~5 km after ~80 min"}
    report["drift_stop"] = {"iterations": _stop_history(stop), "paper": {"dv_m_s": 0.3, "duration_min": 25}}
    # the option: a sequence of three smaller burns (each within 30 % duty over an orbit), same arrival
    seq = fm.drift_stop(make, x1, x2, da0, 220e3, 3.5 * 86400.0, n_burns=3, duty=0.3)
    report["drift_stop_sequence"] = {"n_burns": 3, "duty": 0.3, "iterations": _stop_history(seq)}
    say(f"separation: {sep['drift_per_orbit_m'] / 1e3:.2f} km/orbit, 220 km after {sep['time_to_target_days']:.2f} d; "
        f"drift stop {stop[-1]['plan'][0][1]:.3f} m/s, residual drift {stop[-1]['drift_per_orbit_m']:.1f} m/orbit; "
        f"or 3 burns " + " + ".join(f"{b[1]:.3f}" for b in seq[-1]["plan"]) +
        f" m/s, residual {seq[-1]['drift_per_orbit_m']:.1f} m/orbit")
    return sep


def _pointing(report, say):
    make30 = model_factory(30)
    xa = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM_EARTH)
    tau = 220e3 / np.linalg.norm(xa[3:])
    xb = Propagator(make30()).propagate(xa, -tau).final_state
    ta, tb = (Propagator(make30()).propagate(x, 1.5 * 86400.0) for x in (xa, xb))
    da = [fit_trajectory(ta, EPOCH, start=s).mean_sma_m - fit_trajectory(tb, EPOCH, start=s).mean_sma_m
          for s in np.arange(0.0, 86400.0, 10800.0)]
    report["mean_sma_difference"] = {"values_m": da, "scatter_m": float(np.std(da)), "paper": "< 1 m"}
    a300 = 6378137.0 + 300e3
    xa = kepler_to_cartesian([a300, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM_EARTH)
    xb = Propagator(make30()).propagate(xa, -170e3 / np.linalg.norm(xa[3:])).final_state
    pa, pb = (Propagator(make30()).propagate(x, 7.2 * 86400.0) for x in (xa, xb))
    point = fm.relative_pointing_study(pa, pb, EPOCH)
    report["relative_pointing"] = {k: point[k] for k in ("pitch_max", "pitch_rms", "yaw_max", "yaw_rms",
                                                         "position_error_max_m")}
    report["relative_pointing"]["paper"] = {"budget_mrad": 0.5, "typical_mrad": 0.15, "positions_km": "1-20"}
    say(f"mean-a difference scatter {np.std(da):.3f} m; pointing: pitch {point['pitch_max'] * 1e3:.3f} mrad max, "
        f"yaw {point['yaw_max'] * 1e3:.3f} mrad max")
    return point


def _station_keeping(report, say):
    # Table 2 conditions, half-way through a cycle, with an MSIS density forecast
    dens = fm.msis_daily_density(Epoch("2002-05-01T00:00:00"), 480e3, [170.0] * 200, 180.0, samples=8)
    plan = fm.plan_station_keeping(200e3, -6.0, 6878e3, 0.0011, 1.56e-5, dens)
    report["station_keeping"] = {"state": {"L_km": 200.0, "da_m": -6.0}, "forecast": "F10.7 170, 81-day 180",
                                 **plan}
    say(f"station keeping: next burn at day {plan['burn']['t_days']:.0f} (exit in {plan['exit_without_burn_days']:.0f} d "
        f"without it), dv {plan['burn']['dv_m_s'] * 100:.2f} cm/s, then {plan['days_in_box_after_burn']:.0f} d in the box")


def _cycles(job, ctx, report):
    if not (job.cycle_days > 0 and job.cycles):
        return []
    cycles = job.cycles
    ctx.progress.say(f"drift cycles: {len(cycles)} case(s) of " + ", ".join(f"{c['days']:.0f}" for c in cycles) +
                     f" days ({'in parallel, ' if len(cycles) > 1 else ''}a few minutes each)")
    results = ctx.runner.run([Task(c["label"], _run_cycle, (c,), size=float(c["days"])) for c in cycles],
                             ctx.progress, unit="day", desc="drift cycles")
    report["table2_simulation"] = []
    for case, cycle in zip(cycles, results):
        closed = math.isfinite(cycle["t_cyc_days"])
        report["table2_simulation"].append({
            "label": case["label"], "dL_max_km": cycle["dL_max_km"], "da_max_m": cycle["da_max_m"],
            "t_cyc_days": cycle["t_cyc_days"] if closed else None, "cycle_closed": closed,
            "t_Lmin_days": cycle["t_Lmin_days"], "days_simulated": float(case["days"]),
            "density_scale": float(case["density_scale"]), "db_model": case["db_model"],
            "mean_density": cycle["rho_mean"], "da_daily_scatter_m": cycle["da_scatter_m"],
            "fill_box": bool(case.get("fill_box", True)),
            "outputs": "t_cyc (DL imposed by the initial Da)" if case.get("fill_box", True) else "DL, Da_max and t_cyc",
            "paper": {"dL_max_km": 90, "da_max_m": 15.5, "t_cyc_days": 174}})
        tc = f"t_cyc {cycle['t_cyc_days']:.0f} d" if closed else \
            f"cycle not closed in {case['days']:.0f} d (closest approach at day {cycle['t_Lmin_days']:.0f})"
        ctx.progress.say(f"drift cycle [{case['label']}]: DL_max {cycle['dL_max_km']:.1f} km, Da_max "
                         f"{cycle['da_max_m']:.1f} m, {tc} (paper 90 km, 15.5 m, 174 d)")
    return list(zip(cycles, results))


def formation_stage(job, ctx) -> dict:
    """Every part of the study; writes ``report.json``, ``report.md`` and the figures into the stage."""
    t_start = time.perf_counter()
    say = ctx.progress.say
    report = {"paper": PAPER}
    _tables(report, say, job.isp)
    sep = _separation(report, say)
    point = _pointing(report, say)
    _station_keeping(report, say)
    cycles = _cycles(job, ctx, report)
    report["wall_s"] = time.perf_counter() - t_start
    write_json(ctx.path / "report.json", report)
    formation_figures(ctx.path, sep, point, cycles)
    report_markdown(report).write(ctx.path / "report.md")
    return {k: report[k] for k in ("table2_prediction", "correction_burn", "separation", "mean_sma_difference",
                                   "relative_pointing", "wall_s")} | ({"table2_simulation": report["table2_simulation"]}
                                                                     if "table2_simulation" in report else {})


def report_markdown(rep: dict) -> Report:
    """``report.md``: every figure of the study beside the paper's."""
    r = Report("GRACE formation flight dynamics")
    r.para(f"After {rep['paper']}.")
    t1 = rep["table1_pitch_deg"]
    r.heading("Table 1: pitch angle [deg] for separations 100, 170, 270, 500 km")
    r.table(["altitude [km]", "computed", "paper"], [[h, ", ".join(f"{v:.2f}" for v in t1["computed"][h]),
                                                      ", ".join(f"{v:.2f}" for v in t1["paper"][h])]
                                                     for h in t1["computed"]])
    p2, cb = rep["table2_prediction"], rep["correction_burn"]
    r.heading("Table 2 and the correction burn")
    rows = [["Da_max [m] (prediction)", f"{p2['da_max_m']:.1f}", p2["paper"]["da_max_m"]],
            ["t_cyc [d] (prediction)", f"{p2['t_cyc_days']:.0f}", p2["paper"]["t_cyc_days"]],
            ["correction dv [cm/s]", f"{cb['dv_cm_s']:.2f}", cb["paper"]["dv_cm_s"]],
            [f"correction fuel [g] (Isp {cb['isp_s']:g} s; the paper's 6.6 g implies {cb['paper_fuel_implies_isp_s']:.0f} s)",
             f"{cb['fuel_g']:.1f}", cb["paper"]["fuel_g"]],
            ["correction duration [s]", f"{cb['duration_s']:.0f}", cb["paper"]["duration_s"]]]
    for c in rep.get("table2_simulation", []):
        tc = f"{c['t_cyc_days']:.0f}" if c["cycle_closed"] else f"not closed in {c['days_simulated']:.0f} d"
        rows += [[f"DL_max [km] ({c['label']})", f"{c['dL_max_km']:.1f}", c["paper"]["dL_max_km"]],
                 [f"Da_max [m] ({c['label']})", f"{c['da_max_m']:.1f}", c["paper"]["da_max_m"]],
                 [f"t_cyc [d] ({c['label']})", tc, c["paper"]["t_cyc_days"]]]
    r.table(["figure", "computed", "paper"], rows)
    if rep.get("table2_simulation"):
        r.para("A case that fills the box is constrained: its initial Da is iterated until DL reaches the paper's "
               "90 km, so only t_cyc is an output (and with the paper's density and DB, it reproduces the row by "
               "construction); a free case starts from eq. (5)'s Da, and DL, Da_max and t_cyc are all outputs.")
    s, pt = rep["separation"], rep["relative_pointing"]
    r.heading("Separation, drift stop, mean elements and pointing")
    r.bullets([f"drift after the separation: {s['drift_per_orbit_m'] / 1e3:.2f} km per orbit; 220 km after "
               f"{s['time_to_target_days']:.2f} d (paper: 3-4 d)",
               f"drift stop: {rep['drift_stop']['iterations'][-1]['plan'][0][1]:.3f} m/s (paper: 0.3 m/s), residual "
               f"drift {rep['drift_stop']['iterations'][-1]['drift_per_orbit_m']:.1f} m per orbit",
               f"mean semi-major axis difference scatter {rep['mean_sma_difference']['scatter_m']:.3f} m (paper: < 1 m)",
               f"TLE-based line of sight over a week: pitch {pt['pitch_max'] * 1e3:.3f} mrad, yaw {pt['yaw_max'] * 1e3:.3f} "
               "mrad at most (budget 0.5 mrad)"])
    for png in ("separation.png", "phase_plane.png", "pointing_errors.png"):
        r.figure(png)
    return r
