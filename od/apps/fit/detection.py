"""Maneuver detection from laser ranges alone: the burns of a span found without the plan.

1. **Windows.**  The span is cut into consecutive windows of ``window_days``, each fitted on its own
   (tasks of the study's runner) with the job's force model less the empirical accelerations, from
   the job's a-priori (an element set: its phase search and growing arc).
2. **Flags.**  A window whose residual RMS exceeds ``rms_threshold_m`` holds an event; two clean
   neighbours whose osculating semi-major axes at their common boundary differ by more than
   ``da_threshold_m`` had one between their passes (an along-track dv of 1 mm/s changes the semi-major
   axis by 2 dv / n, about 2 m).
3. **Localisation.**  Around each flag (a flagged window with ``scan_days`` before it; a flagged
   boundary with ``scan_days`` either side) the arc is fitted without a burn,
   then the burn time tau is scanned on a ``scan_step_s`` grid by linearised least squares: the
   columns of an impulsive RTN dv at tau are the measurement partials times the state transition
   from tau (``Phi(t, 0) Phi(tau, 0)^-1``), zero before tau; the grid's chi-square minimum is refined
   on a finer grid, and the interval where the chi-square stays within ``window_chi2`` of it (in units
   of the scaled residuals) is the event's time window.  The radial dv has a tight a-priori
   (``radial_sigma_m_s``): orbit-control thrusters fire along and across the track, and a free radial
   dv trades against the time.  The arc is fitted again with a short finite
   burn at tau; while its RMS still exceeds the threshold, a further burn is scanned for (a pair of
   burns an orbit or two apart).
4. **Report.**  Each event with its time, window and RTN dv, matched to the plan's burns (within
   :data:`MATCH_WINDOW_S`); an event with no planned burn there is a false alarm.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from models.constants import GM_EARTH
from models.frames import rtn_matrix
from models.time import Epoch

from ..study import Task
from .fitting import fit

__all__ = ["DEFAULT_DETECTION", "detect", "MATCH_WINDOW_S"]

DEFAULT_DETECTION = {"window_days": 2.0, "rms_threshold_m": 0.5, "da_threshold_m": 1.0, "scan_days": 1.0,
                     "scan_step_s": 120.0, "fine_step_s": 10.0, "window_chi2": 9.0, "max_burns": 3, "degree": 40,
                     "radial_sigma_m_s": 2e-3}
MATCH_WINDOW_S = 900.0
_BURN_S = 10.0          #: the finite burn the localised event is fitted with [s]


def _lean(job, lo, hi, burns=()):
    """The detection fit of [lo, hi): the job's model without empirical accelerations or planned burns."""
    det = job.detection
    forces = {**job.forces, "empirical": "none", "degree": min(int(job.forces.get("degree", 40)), det["degree"]),
              "gradient_degree": min(20, det["degree"])}
    return dataclasses.replace(job, epoch=lo, fit_from=lo, fit_until=hi, burns=list(burns), forces=forces,
                               validate=None, ablation=False, calibration=None, detection=None)


def _rms(sol):
    keep = ~np.asarray(sol.edited, bool)
    return float(np.sqrt(np.mean(np.asarray(sol.postfit)[keep] ** 2))) if keep.any() else math.inf


def _sma(x):
    r, v = np.linalg.norm(x[:3]), np.linalg.norm(x[3:])
    return 1.0 / (2.0 / r - v * v / GM_EARTH)


def window_fit(job, lo_iso, hi_iso, tracking, progress=None) -> dict:
    """One detection window (a task): its RMS and its orbit's semi-major axis at both ends."""
    lo, hi = Epoch(lo_iso), Epoch(hi_iso)
    try:
        problem, sol, ctx = fit(_lean(job, lo, hi), tracking, judge=False)
    except Exception as exc:                                       # noqa: BLE001 - a window without data
        return {"from": lo_iso, "until": hi_iso, "ranges": 0, "error": str(exc).splitlines()[0]}
    problem.set_values(sol.values)
    traj = problem.propagate(variational=False, t_end=hi - lo)
    ends = traj.state(np.array([0.0, hi - lo]))
    return {"from": lo_iso, "until": hi_iso, "ranges": int(len(problem.measurements)),
            "passes": int(np.unique(problem.measurements.arc).size), "rms_m": _rms(sol),
            "converged": bool(sol.converged), "sma_start_m": _sma(ends[0]), "sma_end_m": _sma(ends[1])}


def _scan(problem, sol, traj, taus, radial_sigma=math.inf):
    """chi-square of the arc's linearised fit with an impulsive RTN dv at each tau (sorted), and the dv."""
    m = problem.measurements
    rows = np.arange(len(m))
    keep = ~np.asarray(sol.edited, bool)
    w = np.where(keep, 1.0 / m.sigma ** 2, 0.0)
    value, A = problem.predict(traj, rows)
    r = m.value - value
    _, H_state = _state_partials(problem, traj, m.t)                 # d value / d state at the time tags
    Phi_t = traj.full_many(m.t)[:, 6:].reshape(len(m), 6, -1)[:, :, :6]
    prior = np.where(np.isfinite(problem.sigma0), 1.0 / problem.sigma0 ** 2, 0.0)
    N0 = A.T @ (A * w[:, None]) + np.diag(prior)
    b0 = A.T @ (w * r)
    chi = np.empty(taus.size)
    dvs = np.empty((taus.size, 3))
    for k, tau in enumerate(taus):
        full = traj.full_many(np.array([tau]))[0]
        Phi_tau = full[6:].reshape(6, -1)[:, :6]
        x_tau = full[:6]
        R = rtn_matrix(x_tau[:3], x_tau[3:])
        G = np.linalg.solve(Phi_tau, np.vstack([np.zeros((3, 3)), R.T]))     # d x0 / d dv_rtn at tau
        B = np.einsum("ni,nij,jk->nk", H_state, Phi_t, G)
        B[m.t < tau] = 0.0
        N = np.block([[N0, A.T @ (B * w[:, None])], [B.T @ (A * w[:, None]), B.T @ (B * w[:, None])]])
        N[A.shape[1], A.shape[1]] += 1.0 / radial_sigma ** 2          # the radial dv's a-priori (zero)
        b = np.concatenate([b0, B.T @ (w * r)])
        d = 1.0 / np.sqrt(np.where(np.diag(N) > 0, np.diag(N), 1.0))
        x = d * np.linalg.lstsq(d[:, None] * N * d[None, :], d * b, rcond=None)[0]
        res = r - A @ x[:A.shape[1]] - B @ x[A.shape[1]:]
        chi[k] = float(np.sum(w * res ** 2))
        dvs[k] = x[A.shape[1]:]
    return chi, dvs


def _state_partials(problem, traj, t):
    """(values, d value / d state at the time tag (N, 6)) of the arc's rows: the measurement models'
    own state partials, the modifiers applied."""
    value, H, _ = problem._predict_rows(traj, np.arange(len(problem.measurements)), True)
    return value, H


def localise(job, lo_iso, hi_iso, tracking, clean_until_iso=None, progress=None) -> dict:
    """The events of the arc [lo, hi) (a task): burns scanned for one at a time while the arc's RMS
    exceeds the threshold.  The first scan is linearised about the orbit fitted to the ranges before
    ``clean_until`` alone (an arc holding a burn of 0.1 m/s fitted without it goes nowhere), carried
    over the whole arc; each later scan about the arc's fit with the events found so far."""
    det = job.detection
    lo, hi = Epoch(lo_iso), Epoch(hi_iso)
    burns, events, history = [], [], []
    if clean_until_iso is not None:
        pre_problem, pre_sol, _ = fit(_lean(job, lo, Epoch(clean_until_iso)), tracking, judge=False)
        problem, _, ctx = fit(_lean(job, lo, hi), tracking, solve_it=False)
        pre_problem.set_values(pre_sol.values)          # the model's parameters: the clean arc's estimates
        x0 = pre_problem.cartesian(np.asarray(pre_sol.values))[0]
        problem = problem.with_measurements(start=x0)
        traj = problem.propagate(variational=False)
        res = problem.measurements.value - problem.predict(traj, np.arange(len(problem.measurements)),
                                                           partials=False)[0]
        sol = _Linearised(problem, res)
        history.append(float(np.sqrt(np.mean(res ** 2))))
    else:
        problem, sol, ctx = fit(_lean(job, lo, hi), tracking, judge=False)
        history.append(_rms(sol))
    for _ in range(det["max_burns"]):
        if history[-1] <= det["rms_threshold_m"]:
            break
        problem.set_values(sol.values)
        traj = problem.propagate(variational=True)
        t_end = float(problem.measurements.t.max())
        taus = np.arange(float(problem.measurements.t.min()) + 60.0, t_end - 60.0, det["scan_step_s"])
        taus = taus[[not any(abs(ta - (b["time"] - lo)) < 1800.0 for b in burns) for ta in taus]]
        if clean_until_iso is not None and not burns:
            # the burn comes after the ranges the clean arc fits
            t_clean = problem.measurements.t[problem.measurements.t < (Epoch(clean_until_iso) - lo)]
            taus = taus[taus > (t_clean.max() if t_clean.size else -np.inf)]
        chi, _ = _scan(problem, sol, traj, taus, det["radial_sigma_m_s"])
        best_k = int(np.argmin(chi))
        best = float(taus[best_k])
        fine = np.arange(best - det["scan_step_s"], best + det["scan_step_s"] + 1e-6, det["fine_step_s"])
        chi_f, dv_f = _scan(problem, sol, traj, fine, det["radial_sigma_m_s"])
        k = int(np.argmin(chi_f))
        tau = float(fine[k])
        # the time window: where the chi-square stays within window_chi2 variance factors of its minimum
        dof = max(int((~np.asarray(sol.edited, bool)).sum()) - len(sol.names) - 3, 1)
        var = max(chi_f[k] / dof, 1.0)
        inside = np.concatenate([taus[chi <= chi_f[k] + det["window_chi2"] * var],
                                 fine[chi_f <= chi_f[k] + det["window_chi2"] * var]])
        burns.append({"name": f"event{len(burns) + 1}", "time": lo + tau, "duration_s": _BURN_S,
                      "dv_sigma_m_s": [det["radial_sigma_m_s"], 1.0, 1.0],
                      "dv_start_m_s": tuple(float(v) for v in dv_f[k])})
        problem, sol, ctx = fit(_lean(job, lo, hi, burns), tracking, judge=False)
        history.append(_rms(sol))
        events.append({"time": (lo + tau).iso("UTC", 0), "window": [(lo + float(inside.min())).iso("UTC", 0),
                                                                    (lo + float(inside.max())).iso("UTC", 0)],
                       "rms_after_m": history[-1]})
    # the final fit's dv of every event (a later burn refits the earlier ones)
    for b, e in zip(burns, events):
        e["dv_rtn_m_s"] = [float(sol.values[sol.names.index(f"{b['name']}.dv{i}")]) for i in range(3)]
    return {"from": lo_iso, "until": hi_iso, "rms_m": history, "events": events}


class _Linearised:
    """The scan's reference when it is not a fit: the problem's current values, no row edited."""

    def __init__(self, problem, residuals):
        self.values = problem.values()
        self.names = problem.names
        self.postfit = residuals
        self.edited = np.zeros(residuals.size, bool)
        self.row_sigma = problem.measurements.sigma


def _match(events, plan):
    """Each event's nearest planned burn within MATCH_WINDOW_S (None: a false alarm), and the plan's misses."""
    out, hit = [], set()
    for e in events:
        t = Epoch(e["time"])
        near = min(plan, key=lambda b: abs(b["time"] - t), default=None)
        dt = None if near is None else float(t - near["time"])
        ok = near is not None and abs(dt) <= MATCH_WINDOW_S
        if ok:
            hit.add(near["name"])
        out.append({**e, "planned": near["name"] if ok else None, "offset_s": dt if ok else None})
    return out, [b["name"] for b in plan if b["name"] not in hit]


def detect(job, tracking, runner, progress) -> dict:
    """Detection over the whole of the job's tracking: the windows, the flags, the events, the match."""
    det = job.detection
    first, last = tracking.epoch_at(tracking.seconds.min()), tracking.epoch_at(tracking.seconds.max())
    start = Epoch.from_mjd(math.floor(float(first.mjd("UTC"))))
    n = int(math.ceil((last - start) / (det["window_days"] * 86400.0)))
    edges = [start + k * det["window_days"] * 86400.0 for k in range(n + 1)]
    tasks = [Task(f"window:{k}", window_fit, (job, edges[k].iso("UTC", 3), edges[k + 1].iso("UTC", 3), tracking))
             for k in range(n)]
    windows = runner.run(tasks, progress, unit="fit", desc="detection windows", on_error="return")
    windows = [w if isinstance(w, dict) else {"from": t.args[1], "until": t.args[2], "ranges": 0, "error": w.error}
               for w, t in zip(windows, tasks)]
    flags = []
    for k, w in enumerate(windows):
        if w.get("rms_m", 0.0) > det["rms_threshold_m"]:
            # the arc scanned starts scan_days before the window: a burn just after the window's start
            # needs ranges before it to be placed
            flags.append(("window", k, Epoch(w["from"]) - det["scan_days"] * 86400.0, Epoch(w["until"]),
                          Epoch(w["from"])))
    for k in range(len(windows) - 1):
        a, b = windows[k], windows[k + 1]
        if "sma_end_m" in a and "sma_start_m" in b and a["rms_m"] <= det["rms_threshold_m"] \
                and b["rms_m"] <= det["rms_threshold_m"]:
            da = b["sma_start_m"] - a["sma_end_m"]
            a["da_next_m"] = da
            if abs(da) > det["da_threshold_m"]:
                edge = Epoch(a["until"])
                flags.append(("boundary", k, edge - det["scan_days"] * 86400.0, edge + det["scan_days"] * 86400.0,
                              None))
    scans = [Task(f"scan:{kind}:{k}", localise, (job, lo.iso("UTC", 3), hi.iso("UTC", 3), tracking,
                                                None if clean is None else clean.iso("UTC", 3)))
             for kind, k, lo, hi, clean in flags]
    found = runner.run(scans, progress, unit="scan", desc="localisation", on_error="return")
    events = [e for f in found if isinstance(f, dict) for e in f["events"]]
    events, missed = _match(events, job.burns)
    return {"settings": dict(det), "windows": windows,
            "flags": [{"kind": kind, "index": k, "from": lo.iso("UTC", 0), "until": hi.iso("UTC", 0)}
                      for kind, k, lo, hi, _ in flags],
            "scans": [f if isinstance(f, dict) else {"error": f.error} for f in found],
            "events": events, "missed": missed, "false_alarms": sum(e["planned"] is None for e in events)}
