"""`od calibrate`: maneuver calibration end to end (the toolkit's main job).

1. Truth: propagate the satellite with the truth force model and the finite burn
   (thrust, mass flow), simulate GPS code/phase and SLR.
2. Estimation (batch least squares, reduced dynamic): a deliberately different
   force model; the epoch state, Cd, Cr, piecewise RTN empirical accelerations
   (intervals reorganised so none straddles the burn's start or end), the GPS
   ambiguities and epoch clocks, and the burn's dv as a constant acceleration over
   the known burn time, starting from the telemetry (Tsiolkovsky) value.
3. The same fit without the burn modelled, to show what calibration buys.
4. Report: calibrated dv against the truth, orbit error against the truth (RTN),
   residual statistics with and without the burn, SLR residuals (not used in
   the fit) with and without calibration, figures; all written atomically.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from measurements.gps import almanac_constellation
from measurements.models import slr_range
from measurements.simulator import simulate
from measurements.slr import load_stations
from models.constants import G0
from models.forces import EmpiricalAcceleration, FiniteBurn, Spacecraft
from models.frames import make_rotation, to_rtn
from models.propagation import Propagator
from models.time import Epoch

from .batch import BatchLeastSquares
from .jobs import JobError, SatelliteSpec, _satellite, make_force_model, read_toml
from .output import RunFolder, save_figure, write_json

DEFAULT_CALIBRATE = Path(__file__).with_name("data") / "default_calibrate.toml"
SECTIONS = {"scenario": {"name", "epoch", "duration_h", "duration", "seed", "output_dir"},
            "satellite": None, "burn": {"start", "start_s", "duration", "thrust", "direction_rtn", "isp",
                                        "telemetry_scale"},
            "truth": None, "tracking": None,
            "estimation": {"gravity", "degree", "order", "third_bodies", "atmosphere", "space_weather", "srp",
                           "shadow", "empirical_interval_min", "empirical_sigma", "cd_apriori", "cd_sigma",
                           "cr_apriori", "cr_sigma", "dv_sigma", "x0_error", "sigma_x0", "edit_sigma",
                           "max_iterations", "harris_priester_n"}}


def load_calibration_job(path=None) -> dict:
    p = Path(path) if path is not None else DEFAULT_CALIBRATE
    raw = read_toml(p)
    for sec, val in raw.items():
        if sec not in SECTIONS:
            raise JobError(f"{p}: unknown section [{sec}]; allowed: {', '.join(SECTIONS)}")
        allowed = SECTIONS[sec]
        if allowed is not None:
            bad = set(val) - allowed
            if bad:
                raise JobError(f"{p}: unknown key(s) {', '.join(f'{sec}.{k}' for k in sorted(bad))}; "
                               f"allowed: {', '.join(sorted(allowed))}")
    for sec in ("scenario", "satellite", "burn", "truth", "estimation"):
        if sec not in raw:
            raise JobError(f"{p}: missing section [{sec}]")
    raw["_path"] = str(p)
    return raw


def empirical_intervals(t0, t1, step, burn_start, burn_end, min_len=None):
    """Uniform intervals of ``step`` s, reorganised so that none straddles the burn's start or end:
    the burn gets an interval of its own and leftovers shorter than half a step join a neighbour."""
    min_len = 0.5 * step if min_len is None else min_len
    edges = sorted(set(np.arange(t0, t1, step).tolist() + [t1, burn_start, burn_end]))
    keep = [edges[0]]
    for e in edges[1:]:
        if e in (burn_start, burn_end) or keep[-1] in (burn_start, burn_end) or e - keep[-1] >= min_len or e == edges[-1]:
            keep.append(e)
    # merge a too-short last/first piece that is not a burn edge
    out = []
    for a, b in zip(keep[:-1], keep[1:]):
        if out and b - a < min_len and a not in (burn_start, burn_end) and b not in (burn_start, burn_end) \
                and out[-1][1] not in (burn_start, burn_end):
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def tsiolkovsky_dv(thrust, isp, mass, duration, scale=1.0, offset_deg=0.0):
    """Telemetry dv: f Isp g0 cos(theta) ln(M0 / (M0 - mdot dt)) (calibration paper eq. 1).

    The paper prints the scale factor f inside the logarithm, where a factor of 0.97 would
    dominate the ~1e-5 mass ratio (giving -21 m/s for a 1 cm/s burn); as a thruster
    efficiency it multiplies dv, which is how it is applied here.  ``offset_deg``: the
    thruster's angle to the x axis (GRACE: 9.1 deg per thruster; 0 for the symmetric pair).
    """
    mdot = thrust / (isp * G0)
    return scale * isp * G0 * math.cos(math.radians(offset_deg)) * math.log(mass / (mass - mdot * duration))


def run_calibration(job: dict, progress=print, out_base=None):
    path = job["_path"]
    sc = job["scenario"]
    epoch = Epoch(sc["epoch"], "UTC")
    duration = float(sc.get("duration", sc.get("duration_h", 24.0) * 3600.0))
    seed = int(sc.get("seed", 1))
    sat_raw = dict(job["satellite"])
    sat_raw.pop("burns", None)
    truth_sat = _satellite(sat_raw, 0, path)
    b = job["burn"]
    t_burn = (Epoch(b["start"], "UTC") - epoch) if "start" in b else float(b["start_s"])
    dur = float(b["duration"])
    if not 0 < t_burn < duration - dur:
        raise JobError(f"{path}: burn.start must be inside the arc (0..{duration:.0f} s), got {t_burn:.1f} s")
    thrust, isp = float(b["thrust"]), float(b["isp"])
    direction = np.asarray(b.get("direction_rtn", [0, 1, 0]), float)
    direction /= np.linalg.norm(direction)
    timing = {}
    # ------------------------------------------------------------------ truth
    rotation = make_rotation("iau2006", epoch)
    truth_burn = FiniteBurn(t_burn, t_burn + dur, spacecraft=truth_sat.spacecraft, mode="thrust", thrust=thrust,
                            direction=direction, frame="RTN", isp=isp, name="burn")
    truth_model = make_force_model(job["truth"], {}, epoch, truth_sat, path, extra=[truth_burn], rotation=rotation)
    t0 = time.perf_counter()
    truth = Propagator(truth_model).propagate(truth_sat.x0, duration)
    timing["truth_propagation_s"] = time.perf_counter() - t0
    m_after = truth_sat.spacecraft.mass(t_burn + dur)
    dv_true_mag = isp * G0 * math.log(truth_sat.spacecraft.mass0 / m_after)
    progress(f"truth: {len(truth.steps)} steps in {timing['truth_propagation_s']:.1f} s; burn at {t_burn:.1f} s, "
             f"true dv {dv_true_mag * 100:.4f} cm/s")
    t0 = time.perf_counter()
    tracking = dict(job.get("tracking", {}))
    meas, report = simulate({truth_sat.name: truth}, rotation, tracking, seed=seed, epoch=epoch)
    timing["simulation_s"] = time.perf_counter() - t0
    progress(f"tracking: {len(meas)} measurements in {timing['simulation_s']:.1f} s")
    gps = almanac_constellation(rotation)
    # ------------------------------------------------------------------ estimation
    est = job["estimation"]
    rng = np.random.default_rng(seed + 1000)
    x0_apriori = truth_sat.x0 + np.asarray(est.get("x0_error", [20, -15, 10, 0.02, -0.015, 0.01]), float)
    dv_tel = tsiolkovsky_dv(thrust, isp, truth_sat.spacecraft.mass0, dur, float(b.get("telemetry_scale", 1.0)))
    fm = {k: v for k, v in est.items() if k in ("gravity", "degree", "order", "third_bodies", "atmosphere",
                                                 "space_weather", "srp", "shadow", "harris_priester_n")}
    # bootstrap: the epoch state from a 3-hour fit of the same GPS data (the a-priori state may be
    # kilometres off along track after a day; Gauss-Newton on the full arc would not converge from it)
    t0 = time.perf_counter()
    boot_sat = SatelliteSpec(truth_sat.name, Spacecraft(truth_sat.spacecraft.mass0, truth_sat.spacecraft.drag_area,
                                                        truth_sat.spacecraft.srp_area, truth_sat.name),
                             float(est.get("cd_apriori", 2.0)), float(est.get("cr_apriori", 1.0)), x0_apriori)
    boot_model = make_force_model(fm, {}, epoch, boot_sat, path, rotation=rotation)
    short = meas.subset(meas.t <= min(3 * 3600.0, t_burn))
    boot = BatchLeastSquares(boot_model, x0_apriori, short, gps=gps, kinds=("gps_code", "gps_phase"),
                             sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]),
                             t_end=float(short.t.max()) + 1.0).solve()
    x0_start = boot.values[:6]
    timing["bootstrap_s"] = time.perf_counter() - t0
    progress(f"bootstrap: 3 h state fit in {timing['bootstrap_s']:.1f} s, "
             f"{np.linalg.norm(x0_start[:3] - truth_sat.x0[:3]):.2f} m from the truth epoch position")
    results = {}
    for label, with_burn in (("calibrated", True), ("no burn modelled", False)):
        sat = SatelliteSpec(truth_sat.name, Spacecraft(truth_sat.spacecraft.mass0, truth_sat.spacecraft.drag_area,
                                                       truth_sat.spacecraft.srp_area, truth_sat.name),
                            float(est.get("cd_apriori", 2.0)), float(est.get("cr_apriori", 1.0)), x0_start)
        step = float(est.get("empirical_interval_min", 15.0)) * 60.0
        ivals = empirical_intervals(0.0, duration + 1.0, step, t_burn, t_burn + dur)
        emp = EmpiricalAcceleration(ivals, sigma=float(est.get("empirical_sigma", 5e-9)), estimated=True)
        extra = [emp]
        if with_burn:
            burn = FiniteBurn(t_burn, t_burn + dur, mode="dv", dv=tuple(direction * dv_tel), frame="RTN",
                              name="burn", estimated=True)
            for p in burn.parameters:
                p.sigma = float(est.get("dv_sigma", 0.005))
            extra.append(burn)
        model = make_force_model(fm, {}, epoch, sat, path, extra=extra, rotation=rotation)
        for c in model.components:
            if c.name == "drag":
                c.cd.estimated, c.cd.sigma = True, float(est.get("cd_sigma", 1.0))
            if c.name == "srp":
                c.cr.estimated, c.cr.sigma = True, float(est.get("cr_sigma", 0.5))
        t0 = time.perf_counter()
        bls = BatchLeastSquares(model, x0_start, meas, gps=gps, kinds=("gps_code", "gps_phase"),
                                sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]),
                                edit_sigma=float(est.get("edit_sigma", 5.0)),
                                max_iterations=int(est.get("max_iterations", 10)), t_end=duration,
                                progress=lambda row: progress(f"  {label}: iteration {row['iteration']}: weighted RMS "
                                                              f"{row['weighted_rms']:.3f}, edited {row['edited']}, "
                                                              f"{row['wall_s']:.1f} s"))
        sol = bls.solve()
        wall = time.perf_counter() - t0
        results[label] = _assess(sol, truth, meas, rotation, duration, t_burn, dur, wall, with_burn, direction)
        results[label]["solution"] = sol
        results[label]["intervals"] = ivals
        progress(f"{label}: {'converged' if sol.converged else sol.message} in {wall:.1f} s; 3D orbit RMS "
                 f"{results[label]['orbit_rms_m']['3d'] * 100:.2f} cm; SLR RMS {results[label]['slr']['rms_all_m'] * 100:.2f} cm")
    # the extended Kalman filter with RTS smoother on the same data: DMC empirical accelerations
    t0 = time.perf_counter()
    from .kalman import ExtendedKalmanFilter
    sat = SatelliteSpec(truth_sat.name, Spacecraft(truth_sat.spacecraft.mass0, truth_sat.spacecraft.drag_area,
                                                   truth_sat.spacecraft.srp_area, truth_sat.name),
                        float(est.get("cd_apriori", 2.0)), float(est.get("cr_apriori", 1.0)), x0_start)
    burn = FiniteBurn(t_burn, t_burn + dur, mode="dv", dv=tuple(direction * dv_tel), frame="RTN", name="burn",
                      estimated=True)
    for p in burn.parameters:
        p.sigma = float(est.get("dv_sigma", 0.005))
    dmc = EmpiricalAcceleration([(0.0, duration + 1.0)], estimated=True, sigma=float(est.get("empirical_sigma", 5e-9)))
    model = make_force_model(fm, {}, epoch, sat, path, extra=[dmc, burn], rotation=rotation)
    for comp in model.components:
        if comp.name == "drag":
            comp.cd.estimated, comp.cd.sigma = True, float(est.get("cd_sigma", 1.0))
    ekf = ExtendedKalmanFilter(model, x0_start, meas, gps, sigma_dmc=float(est.get("empirical_sigma", 5e-9)),
                               tau=float(est.get("empirical_interval_min", 15.0)) * 60.0).run()
    te = ekf.extra["epoch_times"]
    d = to_rtn(truth.state(te)[:, :3], truth.state(te)[:, 3:], ekf.extra["epoch_states"][:, :3] - truth.state(te)[:, :3])
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    fp = ekf.extra["final_parameters"]
    dv_ekf = float(np.linalg.norm([fp[f"burn.dv{i}"] for i in range(3)]))
    results["ekf+rts"] = {"wall_s": time.perf_counter() - t0, "epochs": len(te),
                          "orbit_rms_m": {"radial": float(rms[0]), "along": float(rms[1]), "cross": float(rms[2]),
                                          "3d": float(np.sqrt(np.sum(rms ** 2)))},
                          "residuals": ekf.statistics(), "nis_median": float(np.nanmedian(ekf.extra["nis"])),
                          "dv_cm_s": dv_ekf * 100, "dv_error_percent": 100 * (dv_ekf - dv_true_mag) / dv_true_mag,
                          "measurements_per_s": float(len(ekf.kinds) / (time.perf_counter() - t0))}
    progress(f"ekf+rts: {len(te)} epochs in {results['ekf+rts']['wall_s']:.1f} s; 3D orbit RMS "
             f"{results['ekf+rts']['orbit_rms_m']['3d'] * 100:.2f} cm; dv error {results['ekf+rts']['dv_error_percent']:+.3f} %")
    cal = results["calibrated"]
    dv_est = cal["dv_rtn"]
    dv_est_mag = float(np.linalg.norm(dv_est))
    summary = {
        "job": path, "epoch_utc": epoch.iso("UTC"), "burn": {"start_s": t_burn, "duration_s": dur, "thrust_N": thrust,
                                                              "isp_s": isp},
        "dv": {"true_cm_s": dv_true_mag * 100, "telemetry_apriori_cm_s": dv_tel * 100,
               "calibrated_cm_s": dv_est_mag * 100, "calibrated_rtn_cm_s": list(np.asarray(dv_est) * 100),
               "sigma_cm_s": cal["dv_sigma_cm_s"],
               "error_percent": 100 * (dv_est_mag - dv_true_mag) / dv_true_mag,
               "telemetry_error_percent": 100 * (dv_tel - dv_true_mag) / dv_true_mag},
        "tracking": report.as_dict(), "timing_s": timing,
        "runs": {k: {kk: vv for kk, vv in v.items() if kk not in ("solution", "intervals", "series")}
                 for k, v in results.items()},
    }
    with RunFolder(out_base or sc.get("output_dir", "runs"), sc.get("name", "calibration")) as run:
        write_json(run.path / "report.json", summary)
        meas.to_csv(run.path / "measurements.csv")
        from .report import write_residual_report
        batch_runs = {k: v for k, v in results.items() if k != "ekf+rts"}
        for label, res in batch_runs.items():
            tag = "calibrated" if label == "calibrated" else "no_burn"
            summary["runs"][label]["statistics"] = write_residual_report(
                res["solution"], run.path, tag, f"ionosphere-free residuals, batch, {label}", mark=t_burn)
        summary["runs"]["ekf+rts"]["statistics"] = write_residual_report(ekf, run.path, "ekf_rts",
                                                                         "residuals, EKF + RTS smoother", mark=t_burn)
        write_json(run.path / "report.json", summary)
        _plot_empirical(run.path / "empirical_along_track.png", batch_runs, t_burn)
        _plot_orbit_error(run.path / "orbit_error_rtn.png", batch_runs, t_burn)
        _plot_slr(run.path / "slr_residuals.png", batch_runs, t_burn)
    return run.final, summary, results


def _assess(sol, truth, meas, rotation, duration, t_burn, dur, wall, with_burn, direction):
    ts = np.arange(0.0, duration + 1e-9, 30.0)
    xe = sol.trajectory.state(ts)
    xt = truth.state(ts)
    d_rtn = to_rtn(xt[:, :3], xt[:, 3:], xe[:, :3] - xt[:, :3])
    rms = np.sqrt(np.mean(d_rtn ** 2, axis=0))
    stats = sol.statistics()
    # SLR residuals (not used in the fit): all, and within 2 h of the burn above 35 deg (the paper's Table 1)
    stations = load_stations()
    slr = meas.select(kind="slr_range")
    res = np.empty(len(slr))
    elev = np.empty(len(slr))
    for st in dict.fromkeys(slr.other):
        k = slr.other == st
        out = slr_range(sol.trajectory, stations[st], rotation, slr.t[k])
        res[k] = slr.value[k] - out["value"]
        elev[k] = np.degrees(out["elevation"])
    window = (np.abs(slr.t - (t_burn + 0.5 * dur)) < 7200.0) & (elev > 35.0)
    dv = np.zeros(3)
    dv_sig = [0.0, 0.0, 0.0]
    if with_burn:
        dv = np.array([sol.value(f"burn.dv{i}") for i in range(3)])
        dv_sig = [sol.sigma_of(f"burn.dv{i}") * 100 for i in range(3)]
    emp_T = np.array([sol.value(f"emp[{k}].T") for k in range(sum(1 for n in sol.names if n.endswith("].T")))])
    return {"converged": sol.converged, "message": sol.message, "iterations": len(sol.iterations), "wall_s": wall,
            "per_iteration_s": [row["wall_s"] for row in sol.iterations],
            "orbit_rms_m": {"radial": float(rms[0]), "along": float(rms[1]), "cross": float(rms[2]),
                            "3d": float(np.sqrt(np.sum(rms ** 2)))},
            "residuals": {k: v for k, v in stats.items()},
            "slr": {"n": int(len(slr)), "rms_all_m": float(np.sqrt(np.mean(res ** 2))) if len(slr) else float("nan"),
                    "window_n": int(window.sum()),
                    "rms_window_m": float(np.sqrt(np.mean(res[window] ** 2))) if window.any() else float("nan")},
            "cd": sol.value("drag.Cd"), "cr": sol.value("srp.Cr"),
            "dv_rtn": dv.tolist(), "dv_sigma_cm_s": dv_sig,
            "series": {"t": ts, "d_rtn": d_rtn, "slr_t": slr.t, "slr_res": res, "emp_T": emp_T}}


def _fig():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _plot_empirical(path, results, t_burn):
    plt = _fig()
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for k, label in enumerate(results):
        iv = results[label]["intervals"]
        emp_T = results[label]["series"]["emp_T"]
        for (a, b), v in zip(iv, emp_T):
            ax[k].plot([a / 3600.0, b / 3600.0], [v * 1e9, v * 1e9], "b-")
        ax[k].axvline(t_burn / 3600.0, color="r", lw=0.8)
        ax[k].set_ylabel("along-track [nm/s^2]")
        ax[k].set_title(label)
        ax[k].grid(alpha=0.3)
    ax[1].set_xlabel("time since epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)


def _plot_orbit_error(path, results, t_burn):
    plt = _fig()
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for k, label in enumerate(results):
        s = results[label]["series"]
        for j, (lab, col) in enumerate((("radial", "tab:red"), ("along-track", "tab:blue"), ("cross-track", "tab:green"))):
            ax[k].plot(s["t"] / 3600.0, s["d_rtn"][:, j] * 100, color=col, lw=0.8, label=lab)
        ax[k].axvline(t_burn / 3600.0, color="r", lw=0.8)
        ax[k].set_ylabel("estimate - truth [cm]")
        ax[k].set_title(label)
        ax[k].grid(alpha=0.3)
    ax[0].legend(loc="best")
    ax[1].set_xlabel("time since epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)


def _plot_slr(path, results, t_burn):
    plt = _fig()
    fig, ax = plt.subplots(figsize=(9, 4))
    for label, mk in zip(results, ("o", "x")):
        s = results[label]["series"]
        ax.plot(s["slr_t"] / 3600.0, s["slr_res"] * 100, mk, ms=3, label=f"{label} (RMS {results[label]['slr']['rms_all_m'] * 100:.1f} cm)")
    ax.axvline(t_burn / 3600.0, color="r", lw=0.8)
    ax.set_yscale("symlog", linthresh=5)
    ax.set_ylabel("SLR residual [cm]")
    ax.set_xlabel("time since epoch [h]")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def main(args) -> int:
    job = load_calibration_job(args.job)
    folder, summary, results = run_calibration(job, progress=(lambda *a: None) if args.quiet else print,
                                               out_base=args.output)
    dv = summary["dv"]
    print(f"od calibrate: {job['_path']}")
    print(f"  burn dv: calibrated {dv['calibrated_cm_s']:.4f} +- {np.linalg.norm(dv['sigma_cm_s']):.4f} cm/s, "
          f"truth {dv['true_cm_s']:.4f} cm/s: error {dv['error_percent']:+.3f} % "
          f"(telemetry a-priori {dv['telemetry_error_percent']:+.2f} %)")
    for label, r in summary["runs"].items():
        o = r["orbit_rms_m"]
        if label == "ekf+rts":
            print(f"  ekf+rts: orbit RMS vs truth R/T/N {o['radial'] * 100:.2f}/{o['along'] * 100:.2f}/{o['cross'] * 100:.2f} cm "
                  f"(3D {o['3d'] * 100:.2f} cm); dv error {r['dv_error_percent']:+.3f} %; median NIS {r['nis_median']:.2f}; "
                  f"{r['measurements_per_s']:.0f} measurements/s")
            continue
        res = r["residuals"]
        print(f"  {label}: orbit RMS vs truth R/T/N {o['radial'] * 100:.2f}/{o['along'] * 100:.2f}/{o['cross'] * 100:.2f} cm "
              f"(3D {o['3d'] * 100:.2f} cm); code {res['gps_code']['rms']:.3f} m, phase {res['gps_phase']['rms'] * 100:.2f} cm; "
              f"SLR {r['slr']['rms_all_m'] * 100:.2f} cm (burn window, >35 deg: {r['slr']['rms_window_m'] * 100:.2f} cm, "
              f"{r['slr']['window_n']} points); {r['iterations']} iterations, {r['wall_s']:.1f} s")
    print(f"wrote {folder}/")
    for p in sorted(folder.iterdir()):
        print(f"  {p.name}")
    return 0
