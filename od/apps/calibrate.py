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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from measurements.gps import almanac_constellation
from measurements.geometry import slr_range
from measurements.simulator import simulate
from measurements.slr import load_stations
from models.constants import G0
from models.files import DATA_DIR
from models.forces import EmpiricalAcceleration, FiniteBurn, Spacecraft
from models.frames import make_rotation, to_rtn
from models.propagation import Propagator
from models.time import Epoch

from od.estimation import (BatchLeastSquares, ExtendedKalmanFilter, FilterDiverged, Problem,
                           write_residual_report)

from .jobs import (JobError, ParameterSetting, SatelliteSpec, apply_parameter_settings, make_force_model,
                   FORCE_SCHEMA, NUMBER, PARAMETER, check_force_numbers, check_table, checked_name,
                   parameter_setting, read_toml, satellite_spec)
from .output import RunFolder, save_figure, write_json

DEFAULT_CALIBRATE = DATA_DIR / "jobs" / "default_calibrate.toml"
FORCE_KEYS = tuple(FORCE_SCHEMA)
#: the calibration job's tables, checked by the same checker (and force-model schema) as every job file
CALIBRATION_SCHEMA = {
    "scenario": {"name": (str, False), "epoch": (str, True), "duration_h": (NUMBER, False),
                 "duration": (NUMBER, False), "seed": (int, False), "output_dir": (str, False)},
    "burn": {"start": (str, False), "start_s": (NUMBER, False), "duration": (NUMBER, True), "thrust": (NUMBER, True),
             "direction_rtn": (list, False), "isp": (NUMBER, True), "telemetry_scale": (NUMBER, False)},
    "truth": FORCE_SCHEMA,
    "estimation": {**FORCE_SCHEMA, "empirical_interval_min": (NUMBER, False), "empirical_sigma": (NUMBER, False),
                   "cd": (PARAMETER, False), "cr": (PARAMETER, False), "dv": (dict, False),
                   "x0_error": (list, False), "sigma_x0": (list, False), "edit_sigma": (NUMBER, False),
                   "max_iterations": (int, False)},
    "satellite": None, "tracking": None,
}
_POSITIVE = {"scenario": ("duration_h", "duration"), "burn": ("duration", "thrust", "isp", "telemetry_scale"),
             "estimation": ("empirical_interval_min", "empirical_sigma", "edit_sigma", "max_iterations")}


def load_calibration_job(path=None) -> dict:
    """Read and check a calibration job: unknown sections and keys, wrong types, numbers that cannot be
    right (a non-positive duration, thrust, Isp or sigma), a burn outside the arc -- each named."""
    p = Path(path) if path is not None else DEFAULT_CALIBRATE
    raw = read_toml(p)
    for sec, val in raw.items():
        if sec not in CALIBRATION_SCHEMA:
            raise JobError(f"{p}: unknown section [{sec}]; allowed: {', '.join(CALIBRATION_SCHEMA)}")
        if not isinstance(val, dict):
            raise JobError(f"{p}: [{sec}] must be a table")
        if CALIBRATION_SCHEMA[sec] is not None:
            check_table(val, CALIBRATION_SCHEMA[sec], sec, p)
    for sec in ("scenario", "satellite", "burn", "truth", "estimation"):
        if sec not in raw:
            raise JobError(f"{p}: missing section [{sec}]")
    for sec, keys in _POSITIVE.items():
        for k in keys:
            v = raw[sec].get(k)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise JobError(f"{p}: '{sec}.{k}' must be positive and finite, got {v!r}")
    for sec in ("truth", "estimation"):
        check_force_numbers(raw[sec], sec, p)
    d = raw["burn"].get("direction_rtn", [0.0, 1.0, 0.0])
    if len(d) != 3 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in d) or not any(d):
        raise JobError(f"{p}: 'burn.direction_rtn' must be three finite numbers, not all zero, got {d!r}")
    if ("start" in raw["burn"]) == ("start_s" in raw["burn"]):
        raise JobError(f"{p}: give 'burn.start' (UTC) or 'burn.start_s' (s past the epoch), one of them")
    checked_name(raw["scenario"].get("name", "calibration"), "scenario.name", p)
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


@dataclass
class _Case:
    """The calibration case read from the job: the arc, the burn and the parameter settings."""
    path: str
    epoch: Epoch
    duration: float
    seed: int
    truth_sat: SatelliteSpec
    t_burn: float
    dur: float
    thrust: float
    isp: float
    direction: np.ndarray
    est: dict
    cd: ParameterSetting
    cr: ParameterSetting
    dv: ParameterSetting

    def satellite(self, x0):
        """A fresh estimation satellite (own spacecraft) starting from x0 with the a-priori Cd and Cr."""
        t = self.truth_sat.spacecraft
        return SatelliteSpec(self.truth_sat.name, Spacecraft(t.mass0, t.drag_area, t.srp_area, self.truth_sat.name),
                             self.cd.value, self.cr.value, x0, settings={"drag.Cd": self.cd, "srp.Cr": self.cr})

    def burn(self, dv_tel):
        """The estimation model's burn: dv components from the telemetry value, settings from the job."""
        burn = FiniteBurn(self.t_burn, self.t_burn + self.dur, mode="dv", dv=tuple(self.direction * dv_tel),
                          frame="RTN", name="burn", estimated=self.dv.estimate)
        for p in burn.parameters:
            p.sigma = self.dv.sigma
        return burn


def _case(job) -> _Case:
    path = job["_path"]
    sc = job["scenario"]
    epoch = Epoch(sc["epoch"], "UTC")
    duration = float(sc.get("duration", sc.get("duration_h", 24.0) * 3600.0))
    sat_raw = dict(job["satellite"])
    sat_raw.pop("burns", None)
    truth_sat = satellite_spec(sat_raw, 0, path)
    b = job["burn"]
    t_burn = (Epoch(b["start"], "UTC") - epoch) if "start" in b else float(b["start_s"])
    dur = float(b["duration"])
    if not 0 < t_burn < duration - dur:
        raise JobError(f"{path}: burn.start must be inside the arc (0..{duration:.0f} s), got {t_burn:.1f} s")
    direction = np.asarray(b.get("direction_rtn", [0, 1, 0]), float)
    est = job["estimation"]
    return _Case(path, epoch, duration, int(sc.get("seed", 1)), truth_sat, t_burn, dur, float(b["thrust"]),
                 float(b["isp"]), direction / np.linalg.norm(direction), est,
                 parameter_setting(est.get("cd"), "estimation.cd", path, 2.0),
                 parameter_setting(est.get("cr"), "estimation.cr", path, 1.0),
                 parameter_setting(est.get("dv", {"estimate": True, "sigma": 0.005}), "estimation.dv", path, 0.0))


def _truth(case, job, rotation, timing, progress):
    """The truth orbit with the finite burn (thrust and mass flow), and the simulated tracking."""
    truth_sat = case.truth_sat
    truth_burn = FiniteBurn(case.t_burn, case.t_burn + case.dur, spacecraft=truth_sat.spacecraft, mode="thrust",
                            thrust=case.thrust, direction=case.direction, frame="RTN", isp=case.isp, name="burn")
    truth_model = make_force_model(job["truth"], {}, case.epoch, truth_sat, case.path, extra=[truth_burn],
                                   rotation=rotation)
    t0 = time.perf_counter()
    truth = Propagator(truth_model).propagate(truth_sat.x0, case.duration)
    timing["truth_propagation_s"] = time.perf_counter() - t0
    m_after = truth_sat.spacecraft.mass(case.t_burn + case.dur)
    dv_true = case.isp * G0 * math.log(truth_sat.spacecraft.mass0 / m_after)
    progress(f"truth: {len(truth.steps)} steps in {timing['truth_propagation_s']:.1f} s; burn at {case.t_burn:.1f} s, "
             f"true dv {dv_true * 100:.4f} cm/s")
    t0 = time.perf_counter()
    meas, report = simulate({truth_sat.name: truth}, rotation, dict(job.get("tracking", {})), seed=case.seed,
                            epoch=case.epoch)
    timing["simulation_s"] = time.perf_counter() - t0
    progress(f"tracking: {len(meas)} measurements in {timing['simulation_s']:.1f} s")
    return truth, meas, report, dv_true


def _bootstrap(case, meas, gps, fm, rotation, timing, progress):
    """The epoch state from a 3-hour fit of the same GPS data (the a-priori state may be kilometres
    off along track after a day; Gauss-Newton on the full arc would not converge from it)."""
    est = case.est
    x0_apriori = case.truth_sat.x0 + np.asarray(est.get("x0_error", [20, -15, 10, 0.02, -0.015, 0.01]), float)
    t0 = time.perf_counter()
    model = make_force_model(fm, {}, case.epoch, case.satellite(x0_apriori), case.path, rotation=rotation)
    for p in model.parameters():
        p.estimated = False                           # the state only
    short = meas.subset(meas.t <= min(3 * 3600.0, case.t_burn))
    problem = Problem(model, x0_apriori, short, gps=gps, kinds=("gps_code", "gps_phase"),
                      sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=float(short.t.max()) + 1.0)
    x0_start = BatchLeastSquares(problem).solve().values[:6]
    timing["bootstrap_s"] = time.perf_counter() - t0
    progress(f"bootstrap: 3 h state fit in {timing['bootstrap_s']:.1f} s, "
             f"{np.linalg.norm(x0_start[:3] - case.truth_sat.x0[:3]):.2f} m from the truth epoch position")
    return x0_start


def _batch_runs(case, meas, gps, fm, rotation, x0_start, dv_tel, truth, dv_true, progress):
    """Reduced-dynamic batch with the burn calibrated, and without the burn modelled."""
    est = case.est
    results = {}
    for label, with_burn in (("calibrated", True), ("no burn modelled", False)):
        step = float(est.get("empirical_interval_min", 15.0)) * 60.0
        ivals = empirical_intervals(0.0, case.duration + 1.0, step, case.t_burn, case.t_burn + case.dur)
        extra = [EmpiricalAcceleration(ivals, sigma=float(est.get("empirical_sigma", 5e-9)), estimated=True)]
        if with_burn:
            extra.append(case.burn(dv_tel))
        model = make_force_model(fm, {}, case.epoch, case.satellite(x0_start), case.path, extra=extra,
                                 rotation=rotation)
        t0 = time.perf_counter()
        problem = Problem(model, x0_start, meas, gps=gps, kinds=("gps_code", "gps_phase"),
                          sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=case.duration)
        bls = BatchLeastSquares(problem, edit_sigma=float(est.get("edit_sigma", 5.0)),
                                max_iterations=int(est.get("max_iterations", 10)),
                                progress=lambda row: progress(f"  {label}: iteration {row['iteration']}: weighted RMS "
                                                              f"{row['weighted_rms']:.3f}, edited {row['edited']}, "
                                                              f"{row['wall_s']:.1f} s"))
        sol = bls.solve()
        wall = time.perf_counter() - t0
        res = _assess(sol, truth, meas, rotation, case.duration, case.t_burn, case.dur, wall, with_burn)
        res["solution"], res["intervals"] = sol, ivals
        results[label] = res
        progress(f"{label}: {'converged' if sol.converged else sol.message} in {wall:.1f} s; 3D orbit RMS "
                 f"{res['orbit_rms_m']['3d'] * 100:.2f} cm; SLR RMS {res['slr']['rms_all_m'] * 100:.2f} cm")
    return results


def _ekf_run(case, meas, gps, fm, rotation, x0_start, dv_tel, truth, dv_true, progress):
    """The extended Kalman filter with RTS smoother on the same data: DMC empirical accelerations."""
    est = case.est
    t0 = time.perf_counter()
    dmc = EmpiricalAcceleration([(0.0, case.duration + 1.0)], estimated=True,
                                sigma=float(est.get("empirical_sigma", 5e-9)))
    model = make_force_model(fm, {}, case.epoch, case.satellite(x0_start), case.path, extra=[dmc, case.burn(dv_tel)],
                             rotation=rotation)
    apply_parameter_settings(model, {"srp.Cr": ParameterSetting(case.cr.value)})   # the filter carries Cd only
    problem = Problem(model, x0_start, meas, gps=gps, kinds=("gps_code", "gps_phase"),
                      sigma_x0=(10.0, 10.0, 10.0, 0.01, 0.01, 0.01), ambiguity_sigma=10.0)
    ekf = ExtendedKalmanFilter(problem, sigma_dmc=float(est.get("empirical_sigma", 5e-9)),
                               tau=float(est.get("empirical_interval_min", 15.0)) * 60.0).run()
    te = ekf.epoch_times
    d = to_rtn(truth.state(te)[:, :3], truth.state(te)[:, 3:], ekf.epoch_states[:, :3] - truth.state(te)[:, :3])
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    fp = ekf.final_parameters
    dv_ekf = float(np.linalg.norm([fp[f"burn.dv{i}"] for i in range(3)]))
    out = {"wall_s": time.perf_counter() - t0, "epochs": len(te), "converged": ekf.converged, "message": ekf.message,
           "edited": int(ekf.edited.sum()),
           "orbit_rms_m": {"radial": float(rms[0]), "along": float(rms[1]), "cross": float(rms[2]),
                           "3d": float(np.sqrt(np.sum(rms ** 2)))},
           "residuals": ekf.statistics(), "nis_median": float(np.nanmedian(ekf.nis)),
           "dv_cm_s": dv_ekf * 100, "dv_error_percent": 100 * (dv_ekf - dv_true) / dv_true,
           "measurements_per_s": float(len(ekf.kinds) / (time.perf_counter() - t0))}
    progress(f"ekf+rts: {len(te)} epochs in {out['wall_s']:.1f} s, {out['edited']} rows edited; 3D orbit RMS "
             f"{out['orbit_rms_m']['3d'] * 100:.2f} cm; dv error {out['dv_error_percent']:+.3f} %")
    return ekf, out


def run_calibration(job: dict, progress=print, out_base=None):
    case = _case(job)
    timing = {}
    rotation = make_rotation("iau2006", case.epoch)
    truth, meas, report, dv_true = _truth(case, job, rotation, timing, progress)
    gps = almanac_constellation(rotation)
    fm = {k: v for k, v in case.est.items() if k in FORCE_KEYS}
    b = job["burn"]
    dv_tel = tsiolkovsky_dv(case.thrust, case.isp, case.truth_sat.spacecraft.mass0, case.dur,
                            float(b.get("telemetry_scale", 1.0)))
    x0_start = _bootstrap(case, meas, gps, fm, rotation, timing, progress)
    results = _batch_runs(case, meas, gps, fm, rotation, x0_start, dv_tel, truth, dv_true, progress)
    try:
        ekf, results["ekf+rts"] = _ekf_run(case, meas, gps, fm, rotation, x0_start, dv_tel, truth, dv_true, progress)
    except FilterDiverged as exc:                  # the batch fits are kept and written; the filter is marked
        ekf, results["ekf+rts"] = None, {"converged": False, "message": str(exc)}
        progress(f"ekf+rts: {exc}")
    cal = results["calibrated"]
    dv_est = cal["dv_rtn"]
    dv_est_mag = float(np.linalg.norm(dv_est))
    summary = {
        "job": case.path, "epoch_utc": case.epoch.iso("UTC"),
        "burn": {"start_s": case.t_burn, "duration_s": case.dur, "thrust_N": case.thrust, "isp_s": case.isp},
        "dv": {"true_cm_s": dv_true * 100, "telemetry_apriori_cm_s": dv_tel * 100,
               "calibrated_cm_s": dv_est_mag * 100, "calibrated_rtn_cm_s": list(np.asarray(dv_est) * 100),
               "sigma_cm_s": cal["dv_sigma_cm_s"],
               "error_percent": 100 * (dv_est_mag - dv_true) / dv_true,
               "telemetry_error_percent": 100 * (dv_tel - dv_true) / dv_true},
        "tracking": report.as_dict(), "timing_s": timing,
        "runs": {k: {kk: vv for kk, vv in v.items() if kk not in ("solution", "intervals", "series")}
                 for k, v in results.items()},
    }
    sc = job["scenario"]
    with RunFolder(out_base or sc.get("output_dir", "runs"), sc.get("name", "calibration")) as run:
        write_json(run.path / "report.json", summary)
        meas.to_csv(run.path / "measurements.csv")
        batch_runs = {k: v for k, v in results.items() if k != "ekf+rts"}
        for label, res in batch_runs.items():
            tag = "calibrated" if label == "calibrated" else "no_burn"
            summary["runs"][label]["statistics"] = write_residual_report(
                res["solution"], run.path, tag, f"ionosphere-free residuals, batch, {label}", mark=case.t_burn)
        if ekf is not None:
            summary["runs"]["ekf+rts"]["statistics"] = write_residual_report(ekf, run.path, "ekf_rts",
                                                                             "residuals, EKF + RTS smoother",
                                                                             mark=case.t_burn)
        write_json(run.path / "report.json", summary)
        _plot_empirical(run.path / "empirical_along_track.png", batch_runs, case.t_burn)
        _plot_orbit_error(run.path / "orbit_error_rtn.png", batch_runs, case.t_burn)
        _plot_slr(run.path / "slr_residuals.png", batch_runs, case.t_burn)
    return run.final, summary, results


def _assess(sol, truth, meas, rotation, duration, t_burn, dur, wall, with_burn):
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
