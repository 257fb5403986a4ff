"""The precise calibration (seed 001 section 3.3) and its no-calibration baseline: reduced-dynamic batch
least squares on GPS code and phase over the day, and the extended Kalman filter with RTS smoother.

* ``precise``: empirical accelerations reorganised around the burns, each burn a constant RTN
  acceleration with the telemetry as a-priori;
* ``no-calibration``: the same batch with no burn modelled and the empirical accelerations at a POD
  analyst's a-priori sigma -- what calibration is measured against;
* ``precise-ekf``: the EKF with RTS smoother on the same data, DMC empirical accelerations.
"""
from __future__ import annotations

import math
import time

import numpy as np

from models.forces import Drag, EmpiricalAcceleration
from models.frames import to_rtn

from od.estimation import BatchLeastSquares, ExtendedKalmanFilter, FilterDiverged, Problem, Unobservable
from od.estimation.solution import MAX_WEIGHTED_RMS

from ..study.progress import iteration_line
from .fitting import GPS_KINDS, bootstrap_state, estimation_burns, estimation_model, intervals_around, weighted
from .results import MethodResult, burn_entry, data_gap_reason, orbit_error, slr_residuals
from .telemetry import telemetry_values

__all__ = ["reduced_dynamic", "precise", "no_calibration", "precise_ekf"]


def _settings(case, with_burns):
    """(interval step [s], a-priori sigma [m/s^2], intervals, edit sigma) of the batch."""
    est = case.est
    if with_burns:
        step = float(est.get("empirical_interval_min", 15.0)) * 60.0
        sigma = float(est.get("empirical_sigma", 5e-9))
        ivals = intervals_around(0.0, case.duration + 1.0, step, [(b.start, b.end) for b in case.burns])
        return step, sigma, ivals, float(est.get("edit_sigma", 5.0))
    step = float(case.baseline.get("empirical_interval_min", est.get("empirical_interval_min", 15.0))) * 60.0
    sigma = float(case.baseline.get("empirical_sigma", 2e-9))
    # the baseline keeps every row unless told otherwise: editing would reject the very data the
    # unmodelled burn disturbs (the residuals of seed 001 Fig. 3a)
    return step, sigma, intervals_around(0.0, case.duration + 1.0, step, []), \
        float(case.baseline.get("edit_sigma", math.inf))


def _burn_entries(scen, sol, burns, dv_tel, kinds, final=False):
    out = []
    for plan, truth, (dvt, _), burn in zip(scen.case.burns, scen.burns, dv_tel, burns):
        dv = sol.final_values_of(burn.parameters) if final else sol.values_of(burn.parameters)
        out.append(burn_entry(plan.name, dv, sol.covariance_of(burn.parameters), truth, dvt,
                              data_gap_reason(scen, plan, kinds)))
    return out


def reduced_dynamic(scen, x0, with_burns=True, label="precise", progress=lambda *a: None):
    """The day's reduced-dynamic batch: with the burns calibrated (intervals reorganised around
    them, a-priori sigma of the estimation table), or with no burn modelled (uniform intervals,
    the baseline's a-priori sigma)."""
    case, est = scen.case, scen.case.est
    t0 = time.perf_counter()
    step, sigma, ivals, edit = _settings(case, with_burns)
    dv_tel = telemetry_values(scen)
    emp = EmpiricalAcceleration(ivals, sigma=sigma, estimated=True)
    burns = estimation_burns(scen, dv_tel, case.dv_sigma) if with_burns else []
    model = estimation_model(scen, x0, extra=[emp] + burns)
    problem = Problem(model, x0, weighted(scen), gps=scen.gps, kinds=GPS_KINDS,
                      sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=case.duration)
    # the no-calibration baseline shows what the missing burn leaves: its residuals are not judged
    bls = BatchLeastSquares(problem, edit_sigma=edit, max_iterations=int(est.get("max_iterations", 10)),
                            max_weighted_rms=MAX_WEIGHTED_RMS if with_burns else None,
                            progress=iteration_line(progress, label))
    try:
        sol = bls.solve()
        if with_burns:
            sol = _gap_allowance(sol, problem, emp, sigma, bls, progress, label)
    except Unobservable as exc:
        return MethodResult(label, False, f"unobservable: {exc}", wall_s=time.perf_counter() - t0)
    entries = _burn_entries(scen, sol, burns, dv_tel, ("gps_phase",)) if with_burns else []
    orbit, series = orbit_error(sol.trajectory, scen)
    slr, slr_series = slr_residuals(sol.trajectory, scen)
    series.update(slr_series, emp_T=sol.values_of(emp.parameters).reshape(-1, 3)[:, 1], intervals=ivals)
    cd = model.component(Drag).cd if model.component(Drag) is not None else None
    res = MethodResult(label, sol.converged, sol.message, time.perf_counter() - t0, entries, orbit, slr,
                       sol.statistics(), extra={"solution": sol, **series},
                       details={"iterations": len(sol.iterations), "empirical_sigma": sigma,
                                "empirical_interval_s": step,
                                "cd": sol.value(cd) if cd is not None and cd.estimated else None})
    progress(f"{label}: {'converged' if sol.converged else sol.message} in {res.wall_s:.1f} s; 3D orbit RMS "
             f"{orbit['rms_3d_m'] * 100:.2f} cm; SLR RMS {slr['rms_all_m'] * 100:.2f} cm"
             + "".join(f"; {e['name']} {e['error_percent']:+.3f} %" for e in entries))
    return res


def _gap_allowance(sol, problem, emp, sigma, bls, progress, label):
    """Empirical intervals without data hold only their a-priori, which is sized for intervals the
    data constrain; across a gap the dynamics are really only as good as the accelerations the data
    needed elsewhere.  When there are such intervals, their a-priori becomes the RMS (per RTN
    component) of the accelerations fitted where there is data, and the batch is solved again with
    the original a-priori values, so the covariance of burns in a gap carries the gap."""
    t = np.unique(problem.measurements.t)
    empty = [k for k, (a, b) in enumerate(emp.intervals) if not np.any((t >= a) & (t < b))]
    if not empty:
        return sol
    full = [k for k in range(len(emp.intervals)) if k not in empty]
    acc = sol.values_of(emp.parameters).reshape(-1, 3)[full]
    rms = np.maximum(np.sqrt(np.mean(acc ** 2, axis=0)), sigma)
    for k in empty:
        for j in range(3):
            emp.parameters[3 * k + j].sigma = float(rms[j])
    pb = Problem(problem.model, sol.cartesian_state, problem.measurements, gps=problem.gps, kinds=GPS_KINDS,
                 sigma_x0=problem.sigma_x0, t_end=problem.t_end)
    first = dict(zip(problem.parameters, problem.apriori))
    pb.apriori = np.array([first.get(p, a) for p, a in zip(pb.parameters, pb.apriori)])
    progress(f"  {label}: {len(empty)} empirical intervals without data: a-priori "
             f"{', '.join(f'{x * 1e9:.0f}' for x in rms)} nm/s^2 (R, T, N) there, solved again")
    again = BatchLeastSquares(pb, edit_sigma=bls.edit_sigma, max_iterations=bls.max_iter, progress=bls.progress,
                              max_weighted_rms=bls.max_weighted_rms)
    return again.solve()


def precise(scen, x0=None, progress=lambda *a: None) -> MethodResult:
    x0 = bootstrap_state(scen, progress) if x0 is None else x0
    return reduced_dynamic(scen, x0, True, "precise", progress)


def no_calibration(scen, x0=None, progress=lambda *a: None) -> MethodResult:
    x0 = bootstrap_state(scen, progress) if x0 is None else x0
    return reduced_dynamic(scen, x0, False, "no-calibration", progress)


def precise_ekf(scen, x0=None, progress=lambda *a: None) -> MethodResult:
    """The extended Kalman filter with RTS smoother on code and phase: DMC empirical accelerations."""
    case, est = scen.case, scen.case.est
    x0 = bootstrap_state(scen, progress) if x0 is None else x0
    t0 = time.perf_counter()
    dv_tel = telemetry_values(scen)
    dmc = EmpiricalAcceleration([(0.0, case.duration + 1.0)], estimated=True,
                                sigma=float(est.get("empirical_sigma", 5e-9)))
    burns = estimation_burns(scen, dv_tel, case.dv_sigma)
    model = estimation_model(scen, x0, extra=[dmc] + burns, estimate_cr=False)
    problem = Problem(model, x0, weighted(scen), gps=scen.gps, kinds=GPS_KINDS,
                      sigma_x0=(10.0, 10.0, 10.0, 0.01, 0.01, 0.01), ambiguity_sigma=10.0)
    try:
        ekf = ExtendedKalmanFilter(problem, sigma_dmc=float(est.get("empirical_sigma", 5e-9)),
                                   tau=float(est.get("empirical_interval_min", 15.0)) * 60.0).solve()
    except FilterDiverged as exc:
        return MethodResult("precise-ekf", False, str(exc), time.perf_counter() - t0)
    te = ekf.epoch_times
    xt = scen.truth.state(te)
    d = to_rtn(xt[:, :3], xt[:, 3:], ekf.epoch_states[:, :3] - xt[:, :3])
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    entries = _burn_entries(scen, ekf, burns, dv_tel, ("gps_phase",), final=True)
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
