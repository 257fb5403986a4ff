"""`od formation`: the GRACE formation flight-dynamics study (Kirschner, Montenbruck, Bettadpur).

Writes ``report.json`` (every figure beside the paper's value) and PNGs: relative motion after the
separation (Fig. 2), the L-Da phase plane (Fig. 4, the analytical cycle) and the TLE-based pitch/yaw
errors over a week (Fig. 5), the station-keeping planner's proposal, and full-force-model drift
cycles for Table 2's simulation row (NRLMSISE-00 with the real 2002 solar flux on a daily grid; by
default two cases side by side: the paper's mean density with a constant DB, and the plain MSIS density
with the leading spacecraft's ballistic coefficient following its pitch).
"""
from __future__ import annotations

import math
import time

import numpy as np

from models.files import DATA_DIR, save_figure
from models.atmosphere import HarrisPriester
from models.elements import kepler_to_cartesian
from models.ephemeris import make_ephemeris
from models.forces import Drag, EarthGravity, ForceModel, SolarRadiationPressure, Spacecraft, ThirdBody
from models.frames import IAU2006Rotation
from models.gravity import load_field
from models.propagation import Propagator
from models.time import Epoch

from od.apps import formation as fm
from od.apps.jobs import NUMBER
from od.apps.output import RunFolder, write_json
from od.estimation.tlefit import fit_trajectory

EPOCH = Epoch("2002-03-17T09:21:00")      # GRACE launch day
GM = 3.986004415e14


def _factory(degree=30):
    field = load_field("GGM05S", degree)
    rot = IAU2006Rotation(EPOCH)
    eph = make_ephemeris("de421", EPOCH)

    def make():
        sc = Spacecraft(450.0, 1.0, 1.0)
        return ForceModel([EarthGravity(field), ThirdBody("sun"), ThirdBody("moon"), Drag(HarrisPriester(), sc, 2.3),
                           SolarRadiationPressure(sc, 1.3)], rot, eph, sc)
    return make


# the embedded default job (= data/jobs/grace_formation.toml) and the [formation] table's schema.
# Two drift cycles, run side by side (one process each): Table 2's simulation row at the paper's mean
# density with DB held constant, and plain NRLMSISE-00 with the real flux and DB following the pitch
# angle.
DEFAULT_CYCLES = [{"label": "paper density, constant DB", "density_scale": 2.49, "db_model": "constant"},
                  {"label": "NRLMSISE-00 real flux, pitch-following DB", "density_scale": 1.0, "db_model": "pitch2"}]
DEFAULTS = {"cycle_days": 240.0, "output_dir": "runs", "cycle": DEFAULT_CYCLES}
DEFAULT_FORMATION = DATA_DIR / "jobs" / "grace_formation.toml"        # the same, as a file
CYCLE_SCHEMA = {"label": (str, False), "density_scale": (NUMBER, False), "db_model": (str, False),
                "days": (NUMBER, False)}        # days: this case's length (default: formation.cycle_days)
FORMATION_SCHEMA = {"cycle_days": (NUMBER, False), "output_dir": (str, False), "cycle": (list, False),
                    "density_scale": (NUMBER, False), "db_model": (str, False)}   # the last two: one-cycle shorthand
DB_MODELS = ("constant", "pitch2")


def _cycle_case(c, days=None):
    """A drift-cycle case with defaults (those of the first default case; ``days`` if it sets none)
    filled in and its values checked (ValueError naming the key)."""
    case = {**{k: v for k, v in DEFAULT_CYCLES[0].items() if k != "label"}, **c}
    if days is not None:
        case.setdefault("days", float(days))
    if not case["density_scale"] > 0:
        raise ValueError(f"density_scale must be positive, got {case['density_scale']}")
    if case["db_model"] not in DB_MODELS:
        raise ValueError(f"db_model must be one of {', '.join(DB_MODELS)}, got {case['db_model']!r}")
    if "days" in case and not case["days"] > 0:
        raise ValueError(f"days must be positive, got {case['days']}")
    case.setdefault("label", f"density x{float(case['density_scale']):g}, "
                             f"{'constant' if case['db_model'] == 'constant' else 'pitch-following'} DB")
    return case


def _run_cycle(case, progress=None):
    return fm.drift_cycle_simulation(Epoch("2002-04-15T00:00:00"), days=float(case["days"]),
                                     density_scale=float(case["density_scale"]),
                                     pitch_following=case["db_model"] == "pitch2", progress=progress)


def _stop_history(history):
    return [{"plan": h["plan"], "separation_m": h["separation_m"], "drift_per_orbit_m": h["drift_per_orbit_m"]}
            for h in history]


def run_formation(out_base=DEFAULTS["output_dir"], progress=print, cycle_days=DEFAULTS["cycle_days"],
                  cycles=DEFAULT_CYCLES):
    cycles = [_cycle_case(c, cycle_days if cycle_days > 0 else None) for c in cycles]
    t_start = time.perf_counter()
    report = {"paper": "Kirschner, Montenbruck, Bettadpur: Flight dynamics aspects of the GRACE formation flying"}
    # ---------------------------------------------------------------- Table 1 and Table 2
    report["table1_pitch_deg"] = {"computed": fm.table1(), "paper": {300: [0.43, 0.73, 1.16, 2.15],
                                                                     500: [0.42, 0.71, 1.12, 2.08]}}
    lo, hi = fm.db_range_percent()
    report["table1_db_range_percent"] = {"computed": [lo, hi], "paper": [0.14, 0.32],
                                         "model": "DB/B = c pitch^2, c from 0.32 % at 270 km / 500 km"}
    dmax, tcyc = fm.table2_prediction()
    report["table2_prediction"] = {"da_max_m": dmax, "t_cyc_days": tcyc, "width_km": 100,
                                   "paper": {"da_max_m": 15.3, "t_cyc_days": 185}}
    dv, fuel, dur = fm.correction_burn(15.5, 6878e3, 450.0, 0.08, isp=60.0)
    report["correction_burn"] = {"dv_cm_s": dv * 100, "fuel_g": fuel * 1e3, "duration_s": dur,
                                 "paper": {"dv_cm_s": 0.86, "fuel_g": 6.6, "duration_s": 50}}
    progress(f"Table 1 and 2 reproduced: da_max {dmax:.1f} m, t_cyc {tcyc:.0f} d; correction burn {dv * 100:.2f} cm/s")
    # ---------------------------------------------------------------- separation and drift stop
    make = _factory(20)
    x_stage = kepler_to_cartesian([6878137.0, 0.0005, np.radians(89.0), 0.3, 0.0, 0.0], GM)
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
    progress(f"separation: {sep['drift_per_orbit_m'] / 1e3:.2f} km/orbit, 220 km after {sep['time_to_target_days']:.2f} d; "
             f"drift stop {stop[-1]['plan'][0][1]:.3f} m/s, residual drift {stop[-1]['drift_per_orbit_m']:.1f} m/orbit; "
             f"or 3 burns " + " + ".join(f"{b[1]:.3f}" for b in seq[-1]["plan"]) +
             f" m/s, residual {seq[-1]['drift_per_orbit_m']:.1f} m/orbit")
    # ---------------------------------------------------------------- mean semi-major axes and pointing
    make30 = _factory(30)
    xa = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)
    tau = 220e3 / np.linalg.norm(xa[3:])
    xb = Propagator(make30()).propagate(xa, -tau).final_state
    ta, tb = (Propagator(make30()).propagate(x, 1.5 * 86400.0) for x in (xa, xb))
    da = [fit_trajectory(ta, EPOCH, start=s).mean_sma_m - fit_trajectory(tb, EPOCH, start=s).mean_sma_m
          for s in np.arange(0.0, 86400.0, 10800.0)]
    report["mean_sma_difference"] = {"values_m": da, "scatter_m": float(np.std(da)), "paper": "< 1 m"}
    a300 = 6378137.0 + 300e3
    xa = kepler_to_cartesian([a300, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)
    xb = Propagator(make30()).propagate(xa, -170e3 / np.linalg.norm(xa[3:])).final_state
    pa, pb = (Propagator(make30()).propagate(x, 7.2 * 86400.0) for x in (xa, xb))
    point = fm.relative_pointing_study(pa, pb, EPOCH)
    report["relative_pointing"] = {k: point[k] for k in ("pitch_max", "pitch_rms", "yaw_max", "yaw_rms",
                                                         "position_error_max_m")}
    report["relative_pointing"]["paper"] = {"budget_mrad": 0.5, "typical_mrad": 0.15, "positions_km": "1-20"}
    progress(f"mean-a difference scatter {np.std(da):.3f} m; pointing: pitch {point['pitch_max'] * 1e3:.3f} mrad max, "
             f"yaw {point['yaw_max'] * 1e3:.3f} mrad max")
    # station keeping: Table 2 conditions, half-way through a cycle, with an MSIS density forecast
    dens = fm.msis_daily_density(Epoch("2002-05-01T00:00:00"), 480e3, [170.0] * 200, 180.0, samples=8)
    plan = fm.plan_station_keeping(200e3, -6.0, 6878e3, 0.0011, 1.56e-5, dens)
    report["station_keeping"] = {"state": {"L_km": 200.0, "da_m": -6.0}, "forecast": "F10.7 170, 81-day 180",
                                 **plan}
    progress(f"station keeping: next burn at day {plan['burn']['t_days']:.0f} (exit in {plan['exit_without_burn_days']:.0f} d "
             f"without it), dv {plan['burn']['dv_m_s'] * 100:.2f} cm/s, then {plan['days_in_box_after_burn']:.0f} d in the box")
    results = []
    if cycle_days > 0 and cycles:
        progress(f"drift cycles: {len(cycles)} case(s) of " + ", ".join(f"{c['days']:.0f}" for c in cycles) +
                 f" days ({'in parallel, ' if len(cycles) > 1 else ''}a few minutes each)")
        if len(cycles) == 1:
            results = [_run_cycle(cycles[0], progress)]
        else:
            import os
            from concurrent.futures import ProcessPoolExecutor
            with ProcessPoolExecutor(max_workers=min(len(cycles), os.cpu_count() or 1)) as pool:
                results = list(pool.map(_run_cycle, cycles))
        report["table2_simulation"] = []
        for case, cycle in zip(cycles, results):
            closed = math.isfinite(cycle["t_cyc_days"])
            report["table2_simulation"].append({
                "label": case["label"], "dL_max_km": cycle["dL_max_km"], "da_max_m": cycle["da_max_m"],
                "t_cyc_days": cycle["t_cyc_days"] if closed else None, "cycle_closed": closed,
                "t_Lmin_days": cycle["t_Lmin_days"], "days_simulated": float(case["days"]),
                "density_scale": float(case["density_scale"]), "db_model": case["db_model"],
                "mean_density": cycle["rho_mean"], "da_daily_scatter_m": cycle["da_scatter_m"],
                "paper": {"dL_max_km": 90, "da_max_m": 15.5, "t_cyc_days": 174}})
            tc = f"t_cyc {cycle['t_cyc_days']:.0f} d" if closed else \
                f"cycle not closed in {case['days']:.0f} d (closest approach at day {cycle['t_Lmin_days']:.0f})"
            progress(f"drift cycle [{case['label']}]: DL_max {cycle['dL_max_km']:.1f} km, Da_max {cycle['da_max_m']:.1f} m, "
                     f"{tc} (paper 90 km, 15.5 m, 174 d)")
    report["wall_s"] = time.perf_counter() - t_start
    with RunFolder(out_base, "grace-formation") as run:
        write_json(run.path / "report.json", report)
        _figures(run.path, sep, point, list(zip(cycles, results)))
    return run.final, report


def _figures(folder, sep, point, cycles=()):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = sep["t"]
    k = t <= 3 * sep["period"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ax[0].plot(sep["rel_rtn"][k, 1] / 1e3, sep["rel_rtn"][k, 0] / 1e3)
    ax[0].set_xlabel("along-track [km]")
    ax[0].set_ylabel("radial [km]")
    ax[0].set_title("spacecraft 1 relative to 2, first three orbits")
    ax[0].grid(alpha=0.3)
    ax[1].plot(t / 86400.0, sep["arc"] / 1e3)
    ax[1].axhline(220, color="r", lw=0.8)
    ax[1].set_xlabel("days after separation")
    ax[1].set_ylabel("along-track separation [km]")
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, folder / "separation.png")
    da, L, _ = fm.phase_plane(1.56e-5, 2.35e-12, 6878e3, 0.0011, 100e3, 170e3)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(L / 1e3, da, label="analytical (eqs. 4-6, Table 2 inputs)")
    for case, cycle in cycles:
        Lc = np.interp(cycle["fit_t"], cycle["t"], cycle["L"])
        k = np.ones(Lc.size, bool)
        if math.isfinite(cycle["t_cyc_days"]):                    # one cycle, as in the paper's figure
            k = cycle["fit_t"] <= (cycle["t_cyc_days"] + 3.0) * 86400.0
        closed = "" if math.isfinite(cycle["t_cyc_days"]) else f", not closed in {cycle['t'][-1] / 86400:.0f} d"
        ax.plot(Lc[k] / 1e3, cycle["da"][k], ".", ms=3, label=f"numerical, 2002: {case['label']}{closed}")
    ax.legend(fontsize=8)
    ax.set_xlabel("separation L [km]")
    ax.set_ylabel("mean semi-major axis difference [m]")
    ax.set_title("L - Da phase plane of one cycle (Fig. 4)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, folder / "phase_plane.png")
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(point["t"] / 86400.0, point["pitch_error"] * 1e3, lw=0.6, label="pitch")
    ax.plot(point["t"] / 86400.0, point["yaw_error"] * 1e3, lw=0.6, label="yaw")
    ax.axhline(0.5, color="r", lw=0.8)
    ax.axhline(-0.5, color="r", lw=0.8)
    ax.set_xlabel("days after the TLE epoch")
    ax.set_ylabel("pointing error [mrad]")
    ax.set_title("TLE-based line-of-sight error, 300 km, 170 km apart")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, folder / "pointing_errors.png")


def load_formation_job(path):
    """Settings of ``od formation`` from a TOML job with one ``[formation]`` table (keys as in
    ``data/jobs/grace_formation.toml``); unknown keys and wrong types are JobErrors naming the file."""
    from pathlib import Path

    from od.apps.jobs import JobError, check_table, read_toml
    p = Path(path)
    raw = read_toml(p)
    for section in raw:
        if section != "formation":
            raise JobError(f"{p}: unknown section [{section}]; a formation job has only [formation]")
    table = raw.get("formation", {})
    if not isinstance(table, dict):
        raise JobError(f"{p}: [formation] must be a table")
    check_table(table, FORMATION_SCHEMA, "formation", p)
    if "cycle_days" in table and not (math.isfinite(table["cycle_days"]) and table["cycle_days"] >= 0):
        raise JobError(f"{p}: 'formation.cycle_days' must be a finite number >= 0, got {table['cycle_days']!r}")
    out = dict(table)
    if "cycle" in out:
        if "density_scale" in out or "db_model" in out:
            raise JobError(f"{p}: give either [[formation.cycle]] tables or formation.density_scale/db_model, not both")
        for i, c in enumerate(out["cycle"]):
            if not isinstance(c, dict):
                raise JobError(f"{p}: formation.cycle[{i}] must be a table ([[formation.cycle]])")
            check_table(c, CYCLE_SCHEMA, f"formation.cycle[{i}]", p)
    elif "density_scale" in out or "db_model" in out:        # one-cycle shorthand
        out["cycle"] = [{k: out.pop(k) for k in ("density_scale", "db_model") if k in out}]
    for i, c in enumerate(out.get("cycle", [])):
        try:
            _cycle_case(c)
        except ValueError as exc:
            where = f"formation.cycle[{i}]" if "cycle" in table else "formation"
            raise JobError(f"{p}: {where}.{exc}") from None
    return out


def main(args) -> int:
    settings = dict(DEFAULTS)
    if getattr(args, "job", None):
        settings.update(load_formation_job(args.job))
    for key, arg in (("cycle_days", "cycle_days"), ("output_dir", "output")):
        if getattr(args, arg, None) is not None:                 # the command line overrides the job
            settings[key] = getattr(args, arg)
    one = {k: getattr(args, k) for k in ("density_scale", "db_model") if getattr(args, k, None) is not None}
    if one:                                                      # --density-scale / --db-model: one cycle
        first = {k: v for k, v in settings["cycle"][0].items() if k != "label"}
        settings["cycle"] = [{**first, **one}]
    folder, report = run_formation(settings["output_dir"], progress=(lambda *a: None) if args.quiet else print,
                                   cycle_days=float(settings["cycle_days"]), cycles=settings["cycle"])
    print(f"od formation: wrote {folder}/")
    for p in sorted(folder.iterdir()):
        print(f"  {p.name}")
    return 0
