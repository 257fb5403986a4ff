"""Maneuver detection: find the burns of an arc whose burn epochs are not given.

1. **Screening.**  The reduced-dynamic batch with no burn modelled, short empirical intervals
   (``interval_min``, 10 min) and a loose a-priori (``empirical_sigma``, 1e-7 m/s^2) so that a burn
   shows up as an acceleration spike; no editing (the rows a burn disturbs are the evidence).
2. **Candidates.**  Intervals whose RTN acceleration magnitude stands ``threshold`` robust sigmas
   (median + 1.4826 MAD over the arc) above the background and above ``min_acceleration``;
   neighbouring candidate intervals merge.
3. **Refinement.**  Per candidate, a short arc of code and phase (``arc_min`` either side) is fitted
   with a burn of constant RTN acceleration whose duration follows from its dv and the nominal
   thrust (``thrust``, mass); the start is scanned on a grid (``grid_s``) with the dv the peak
   interval implies, the duration is set from the dv fitted at the best start, and the start is
   refined by a parabola through the bracketed chi-square minimum, whose curvature gives the
   start's sigma (delta chi-square = 1).  The burn's radial component has a tight a-priori
   (``radial_sigma``, 2 mm/s): orbit-trim thrusters fire along and across track, and a free radial
   dv would trade against the start time.
4. **Verdict.**  A candidate is a detection when its dv is significant (``min_significance`` sigmas)
   and the burn lowers the short arc's chi-square by at least ``min_chi2_drop``; otherwise it is
   rejected.  A candidate inside a data gap is reported as a possible maneuver in that gap, not
   localisable from the data.  Detections are matched to the truth burns (within 15 min) to score
   hits, start errors and dv errors.
"""
from __future__ import annotations

import math
import time

import numpy as np

from measurements.gps import ShiftedConstellation
from models.forces import EmpiricalAcceleration, FiniteBurn
from models.frames import make_rotation

from od.estimation import BatchLeastSquares, Problem, Unobservable

from .fitting import GPS_KINDS, bootstrap_state, capped_field, estimation_model, intervals_around, weighted
from .results import MethodResult, burn_entry, dv_magnitude
from .scenario import Scenario

DEFAULTS = {"interval_min": 10.0, "empirical_sigma": 1e-7, "threshold": 8.0, "min_acceleration": 5e-7,
            "arc_min": 45.0, "thrust": 0.08, "grid_s": 60.0, "min_significance": 10.0, "min_chi2_drop": 100.0,
            "degree": 40, "radial_sigma": 2e-4}
MATCH_WINDOW = 900.0


def settings(case):
    return {**DEFAULTS, **case.detection}


def screening(scen: Scenario, x0, progress=lambda *a: None):
    """The no-burn reduced-dynamic fit with short intervals and a loose a-priori:
    (solution, empirical accelerations)."""
    case, st = scen.case, settings(scen.case)
    ivals = intervals_around(0.0, case.duration + 1.0, st["interval_min"] * 60.0, [])
    emp = EmpiricalAcceleration(ivals, sigma=st["empirical_sigma"], estimated=True)
    model = estimation_model(scen, x0, extra=[emp])
    pb = Problem(model, x0, weighted(scen), gps=scen.gps, kinds=GPS_KINDS,
                 sigma_x0=case.est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=case.duration)
    sol = BatchLeastSquares(pb, edit_sigma=math.inf, max_iterations=int(case.est.get("max_iterations", 10))).solve()
    progress(f"detection: screening fit {'converged' if sol.converged else 'NOT converged'}, "
             f"{len(ivals)} intervals of {st['interval_min']:.0f} min")
    return sol, emp


def candidates(sol, emp, st):
    """Merged runs of intervals whose acceleration magnitude stands out:
    [(t0, t1, peak |a|, peak interval start, peak interval end), ...]."""
    ivals = emp.intervals
    acc = sol.values_of(emp.parameters).reshape(-1, 3)
    mag = np.linalg.norm(acc, axis=1)
    med = float(np.median(mag))
    mad = 1.4826 * float(np.median(np.abs(mag - med))) or 1e-12
    hit = (mag - med > st["threshold"] * mad) & (mag > st["min_acceleration"])
    out = []
    for k in np.nonzero(hit)[0]:
        a, b = ivals[k]
        if out and abs(out[-1][1] - a) < 1e-6:
            t0, _, pk, pa, pb = out[-1]
            out[-1] = (t0, b, mag[k], a, b) if mag[k] > pk else (t0, b, pk, pa, pb)
        else:
            out.append((a, b, float(mag[k]), a, b))
    return out, {"median_acceleration": med, "robust_sigma": mad, "magnitudes": mag, "accelerations": acc}


class ShortArc:
    """The code and phase of [ta, tb] referred to the arc's first epoch, with its Earth rotation,
    GPS constellation, start state (from the screening trajectory) and field: prepared once per
    candidate, fitted with a burn at each trial start."""

    def __init__(self, scen: Scenario, traj, ta, tb, st):
        data = weighted(scen)
        sub = data.subset((data.t >= ta) & (data.t <= tb))
        self.ta = float(sub.t.min())
        self.arc = sub.rebased(self.ta)
        self.rot = make_rotation("iau2006", self.arc.epoch)
        self.gps = ShiftedConstellation(scen.gps, self.ta, self.rot)
        self.x0 = traj.state(np.array([self.ta]))[0]
        self.field = capped_field(scen, st["degree"])
        self.scen, self.st = scen, st

    def fit(self, start, duration, dv0):
        """(chi-square, solution, burn) with a burn at [start, start + duration] (``duration`` 0: none)."""
        st = self.st
        burn = None
        if duration > 0:
            burn = FiniteBurn(start - self.ta, start - self.ta + duration, mode="dv", dv=tuple(dv0), frame="RTN",
                              name="detected", estimated=True)
            for i, p in enumerate(burn.parameters):   # orbit-trim thrusters fire in the body x-y plane:
                p.sigma = st["radial_sigma"] if i == 0 else 0.1   # along- and cross-track, hardly radially
        model = estimation_model(self.scen, self.x0, extra=[burn] if burn is not None else [], table=self.field,
                                 estimate=False, epoch=self.arc.epoch, rotation=self.rot)
        pb = Problem(model, self.x0, self.arc, gps=self.gps, kinds=GPS_KINDS, sigma_x0=(100.0,) * 3 + (0.1,) * 3)
        sol = BatchLeastSquares(pb, edit_sigma=math.inf, max_iterations=8).solve()
        r = sol.postfit / sol.row_sigma
        return float(np.sum(r ** 2)), sol, burn


def refine(scen: Scenario, traj, cand, st, progress=lambda *a: None):
    """Start, duration and dv of one candidate with sigmas, and its verdict."""
    case = scen.case
    t0, t1, peak, pa, pb = cand
    # the short arc reaches ``arc_min`` of data either side: across a data gap it reaches further
    data_t = np.unique(scen.measurements.t[np.isin(scen.measurements.kind, GPS_KINDS)])
    before, after = data_t[data_t < pa], data_t[data_t > pb]
    if not before.size or not after.size:
        return {"start_s": float("nan"), "false_alarm": True, "candidate_s": [t0, t1],
                "reason": "no tracking on one side of the candidate"}
    if not np.any((data_t >= pa) & (data_t <= pb)):
        # inside a data gap the screening accelerations are the a-priori's: a maneuver may be there,
        # but its epoch cannot be found from these data
        return {"start_s": float("nan"), "false_alarm": False, "in_gap": [float(before[-1]), float(after[0])],
                "candidate_s": [t0, t1], "peak_acceleration_nm_s2": 1e9 * peak,
                "reason": "in a data gap: not localisable"}
    ta = max(0.0, min(pa, float(before[-1])) - st["arc_min"] * 60.0)
    tb = min(case.duration, max(pb, float(after[0])) + st["arc_min"] * 60.0)
    short = ShortArc(scen, traj, ta, tb, st)
    try:
        chi0, _, _ = short.fit(0.0, 0.0, None)
    except Unobservable:
        chi0 = math.inf
    mass = scen.mass0_apriori
    dv = np.array([0.0, peak * (pb - pa), 0.0])          # the peak interval holds about the whole dv
    dur = max(1.0, float(np.linalg.norm(dv)) * mass / st["thrust"])
    cache = {}

    def chi(s):
        key = round(float(s), 3)
        if key not in cache:
            try:
                cache[key] = short.fit(float(s), dur, tuple(dv))
            except Unobservable:
                cache[key] = (math.inf, None, None)
        return cache[key][0]
    starts = np.arange(pa - dur, pb, st["grid_s"])
    starts = starts[(starts > ta + 60.0) & (starts + dur < tb - 60.0)]
    if not starts.size or not np.isfinite(min(chi(s) for s in starts)):
        return {"start_s": float("nan"), "false_alarm": True, "reason": "no burn fits the candidate",
                "candidate_s": [t0, t1]}
    best = float(min(starts, key=chi))
    _, sol, burn = cache[round(best, 3)]
    dv = sol.values_of(burn.parameters)
    dur = max(1.0, float(np.linalg.norm(dv)) * mass / st["thrust"])   # the duration the fitted dv implies
    cache.clear()
    h = st["grid_s"] / 3.0
    for _ in range(8):                                   # walk until the minimum is bracketed
        c = [chi(best - h), chi(best), chi(best + h)]
        if c[1] <= c[0] and c[1] <= c[2]:
            break
        best = best - h if c[0] < c[2] else best + h
    c2, c1, _ = np.polyfit([-h, 0.0, h], c, 2)
    start, sigma_t = best, float("nan")
    if c2 > 0 and abs(c1 / (2 * c2)) <= h:
        start = best - c1 / (2 * c2)
        sigma_t = float(1.0 / math.sqrt(c2))
    chi_best = chi(start)
    _, sol, burn = cache[round(float(start), 3)]
    # delta chi-square = 1 scaled by the fit's chi-square per degree of freedom (the weights do not
    # hold every error); still optimistic where the errors are correlated
    dof = max(1, int(np.count_nonzero(~sol.edited)) - len(sol.values) - sol.eliminated_parameters)
    sigma_t *= math.sqrt(max(1.0, chi_best / dof))
    dv = sol.values_of(burn.parameters)
    cov = sol.covariance_of(burn.parameters)
    mag, sig = dv_magnitude(dv, cov)
    signif = mag / sig if sig > 0 else math.inf
    drop = chi0 - chi_best
    false_alarm = not (signif >= st["min_significance"] and drop >= st["min_chi2_drop"])
    out = {"start_s": float(start), "start_sigma_s": sigma_t, "duration_s": dur, "dv_cm_s": 100 * mag,
           "dv_sigma_cm_s": 100 * sig, "dv_rtn_cm_s": (100 * dv).tolist(), "significance": signif,
           "chi2_drop": drop, "false_alarm": false_alarm, "candidate_s": [t0, t1],
           "peak_acceleration_nm_s2": 1e9 * peak, "short_arc_fits": len(cache), "_cov": cov, "_dv": dv}
    progress(f"detection: candidate {t0:.0f}-{t1:.0f} s -> start {start:.1f} +- {sigma_t:.1f} s, "
             f"{dur:.1f} s, dv {100 * mag:.4f} +- {100 * sig:.4f} cm/s, {signif:.0f} sigma, "
             f"chi2 drop {drop:.0f}{' (false alarm)' if false_alarm else ''}")
    return out


def detection(scen: Scenario, x0=None, progress=lambda *a: None) -> MethodResult:
    """Screen, refine each candidate, match to the truth burns; see the module docstring."""
    t_start = time.perf_counter()
    st = settings(scen.case)
    x0 = bootstrap_state(scen, progress) if x0 is None else x0
    sol, emp = screening(scen, x0, progress)
    cands, background = candidates(sol, emp, st)
    found = [refine(scen, sol.trajectory, c, st, progress) for c in cands]
    gaps = [d for d in found if "in_gap" in d]
    found = [d for d in found if "in_gap" not in d]
    detections = [d for d in found if not d["false_alarm"]]
    entries, matched = [], set()
    for d in detections:
        best = min(scen.burns, key=lambda b: abs(b.start - d["start_s"]), default=None)
        if best is not None and abs(best.start - d["start_s"]) < MATCH_WINDOW and best.name not in matched:
            matched.add(best.name)
            d["matched"] = best.name
            d["start_error_s"] = d["start_s"] - best.start
            d["duration_error_s"] = d["duration_s"] - (best.end - best.start)
            e = burn_entry(best.name, d["_dv"], d["_cov"], best)
            e.update({k: d[k] for k in ("start_s", "start_sigma_s", "start_error_s", "duration_s",
                                        "duration_error_s", "significance")})
            entries.append(e)
        else:
            d["matched"] = None
    missed = [b.name for b in scen.burns if b.name not in matched]
    clean = [{k: v for k, v in d.items() if not k.startswith("_")} for d in found]
    unmatched = [d for d in detections if d.get("matched") is None]
    res = MethodResult("detection", sol.converged, "" if sol.converged else sol.message,
                       time.perf_counter() - t_start, entries, None, None, None,
                       details={"candidates": clean, "hits": len(matched), "burns_count": len(scen.burns), "missed": missed,
                                "rejected_candidates": sum(1 for d in found if d["false_alarm"]),
                                "in_data_gaps": sorted({tuple(d["in_gap"]) for d in gaps}),
                                "gap_candidates": len(gaps),
                                "false_alarms": len(unmatched),
                                "background_acceleration_nm_s2": 1e9 * background["median_acceleration"],
                                "robust_sigma_nm_s2": 1e9 * background["robust_sigma"]})
    progress(f"detection: {len(matched)} of {len(scen.burns)} burns found, {len(unmatched)} false alarm(s), "
             f"{res.details['rejected_candidates']} candidate(s) rejected, "
             f"{len(res.details['in_data_gaps'])} data gap(s) with a possible maneuver, in {res.wall_s:.1f} s")
    return res
