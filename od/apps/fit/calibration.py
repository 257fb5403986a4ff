"""Burn calibration from laser ranges: a fit job with ``[[burns]]`` and a ``[calibration]`` table.

The burns (the operator's plan: median time and duration) fall into groups: burns closer than
``calibration.group_hours`` share one arc.  Per group four fits of the same force model and
corrections, each a task of the study's runner:

* **across**: ``before_days`` before the group's first burn to ``after_days`` after its last, each
  burn a finite burn at its planned time with its RTN velocity change estimated;
* **baseline**: the same arc with no burn modelled (the no-calibration row);
* **pre**: the arc before the first burn alone; **post**: the arc after the last burn alone.

The check of the calibration against itself is the group's net velocity change at ``t*``, the end
of its last burn: the post arc's velocity at t* minus the pre arc's (propagated to t* without the
burns), against the across arc's (the burns' effect on the orbit at t*, the variational partials
times the estimated dv); their difference is weighed with both covariances scaled by the fits'
residuals.  Every ``holdout_every``-th pass after the burns is left out of the across fit and
predicted from it (the held-out passes), and so are the ranges of the ``holdout_hours`` after the arc.

An arc side with fewer than ``min_passes`` passes cannot determine a burn: its group is reported as
undetermined, with no number.  A job with two burns than the data can separate (one of them determined worse than ``separation_sigma_m_s``, from
the across arc's normal equations before any fit) is refused, naming both.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from models.frames import rtn_matrix

from od.estimation.normal import solve_normal

from ..study import Task, TaskError, TaskFailure
from ..study.schema import JobError
from .fitting import fit
from .validation import predict, residual_scale, residual_statistics

__all__ = ["DEFAULT_CALIBRATION", "burn_groups", "calibration_tasks", "calibrate"]

DEFAULT_CALIBRATION = {"before_days": 2.0, "after_days": 2.0, "group_hours": 12.0, "holdout_hours": 12.0,
                       "holdout_every": 3,
                       "min_passes": 3, "separation_sigma_m_s": 1e-3}
ROLES = ("across", "baseline", "pre", "post")
#: the relative cost of a role's arc per day of it (the baseline iterates longest: it cannot fit)
_ARC_WEIGHT = {"across": 1.0, "baseline": 1.5, "pre": 0.5, "post": 0.5}


def burn_groups(burns, group_hours):
    """The burns (in time order) in groups: a burn within ``group_hours`` of the previous one joins its group."""
    groups = []
    for b in burns:
        if groups and (b["time"] - groups[-1][-1]["time"]) < group_hours * 3600.0:
            groups[-1].append(b)
        else:
            groups.append([b])
    return groups


def _start(b):
    return b["time"] - 0.5 * b["duration_s"]


def _end(b):
    return b["time"] + 0.5 * b["duration_s"]


def _spans(group, cal):
    """(start, end) Epochs of each role's arc, and t* (the end of the group's last burn)."""
    first, t_star = _start(group[0]), _end(group[-1])
    lo, hi = first - cal["before_days"] * 86400.0, t_star + cal["after_days"] * 86400.0
    return {"across": (lo, hi), "baseline": (lo, hi), "pre": (lo, first), "post": (t_star, hi)}, t_star


def _passes_between(tracking, lo, hi):
    return int(np.unique(tracking.passes[tracking.between(lo, hi)]).size)


def _element_set_distance(job, epoch, traj, info) -> dict:
    """How far the element set's SGP4 orbit is from the fitted one at the arc's epoch, in RTN [m], and
    the phase search's shift."""
    out = {k: v for k, v in info.get("phase_search", {}).items()}
    if "tle" not in job.apriori:
        return out
    from models.omm import read_element_sets
    from models.tle import SGP4
    r, v = SGP4(read_element_sets(job.apriori["tle"])[-1]).gcrf(epoch)
    x = traj.state(np.array([0.0]))[0]
    R = rtn_matrix(x[:3], x[3:])
    out["element_set_minus_fit_rtn_m"] = (R @ (np.asarray(r).ravel() - x[:3])).tolist()
    return out


def _state_at(problem, sol, t, scale):
    """The fitted orbit's GCRF state at t [s past the arc's epoch] and its covariance (scaled by the
    residuals), through the variational partials of a propagation from the fitted epoch state; with
    the partials of the state at t with respect to every estimated parameter."""
    problem.set_values(sol.values)
    span_end = max(t, problem.t_end) + 60.0
    if t < 0.0:
        raise ValueError("the state is asked before the arc's epoch")
    traj = problem.propagate(variational=True, t_end=span_end)
    x = traj.state(np.array([t]))[0]
    J_orbit = traj.measurement_partials(np.full(6, t), np.eye(6))
    J = np.zeros((6, len(sol.names)))
    J[:, :J_orbit.shape[1]] = J_orbit
    cov = J @ np.asarray(sol.covariance) @ J.T * scale ** 2
    return x, cov, J, traj


def calibration_arc(job, role, group, tracking, progress=None) -> dict:
    """One arc of a burn group (a task): its fit and what the calibration needs of it."""
    cal = job.calibration
    spans, t_star = _spans(group, cal)
    lo, hi = spans[role]
    arc_job = dataclasses.replace(job, epoch=lo, fit_from=lo, fit_until=hi, burns=group if role == "across" else [],
                                  validate=None, ablation=False, calibration=None, detection=None)
    held = held_out(tracking, t_star, hi, job.calibration["holdout_every"]) if role == "across" else None
    # the baseline shows what a fit with no burn leaves: its residuals are the figure, not a failure
    problem, sol, ctx = fit(arc_job, tracking, exclude=held, judge=role != "baseline")
    m = problem.measurements
    edited = np.asarray(sol.edited, bool)
    res = np.asarray(sol.postfit)
    stats = residual_statistics(res, np.asarray(m.other), np.asarray(m.arc), edited)
    scale = residual_scale(sol)
    epoch = ctx["epoch"]
    out = {"role": role, "from": lo.iso("UTC", 0), "until": hi.iso("UTC", 0), "ranges": int(len(m)),
           "passes": int(np.unique(m.arc).size), "rms_m": stats["rms_m"], "edited": stats["edited"],
           "rms_all_m": float(np.sqrt(np.mean(res ** 2))),
           "stations": stats["stations"], "converged": bool(sol.converged), "message": sol.message,
           "iterations": len(sol.iterations), "residual_scale": scale, "seconds": ctx["seconds"],
           "parameters": {n: {"value": float(v), "sigma_scaled": float(math.sqrt(max(c, 0.0)) * scale)}
                          for n, v, c in zip(sol.names, sol.values, np.diag(np.asarray(sol.covariance)))},
           "residuals": {"hours": ((m.t + (epoch - t_star)) / 3600.0).tolist(), "m": res.tolist(),
                         "station": [str(s) for s in m.other], "edited": edited.tolist()}}
    x, cov, J, traj = _state_at(problem, sol, t_star - epoch, scale)
    out["state_at_t_star"] = {"x": x.tolist(), "cov": cov.tolist()}
    out["apriori"] = _element_set_distance(job, epoch, traj, ctx["apriori"])
    if role == "across":
        out.update(_across(job, group, problem, sol, ctx, tracking, J, traj, scale, t_star, hi, held))
    return out


def held_out(tracking, t_star, hi, every):
    """The ranges of every ``every``-th pass after t* (the end of the group's last burn) up to ``hi``,
    the last pass excepted: left out of the across fit and predicted from it (0: none)."""
    if not every:
        return np.zeros(tracking.seconds.size, bool)
    after = tracking.between(t_star, hi)
    passes = np.unique(tracking.passes[after])
    first_time = {p: tracking.seconds[after & (tracking.passes == p)].min() for p in passes}
    # between fitted passes only: the last pass of the arc stays in the fit (a prediction past the
    # last fitted range is an extrapolation, reported separately)
    ordered = sorted(passes, key=first_time.get)[:-1]
    chosen = [p for k, p in enumerate(ordered) if k % every == every - 1]
    return after & np.isin(tracking.passes, chosen)


def _predicted(job, group, problem, sol, ctx, tracking, sel, what) -> dict:
    if not sel.any():
        return {**what, "count": 0, "passes": 0, "rms_m": None, "stations": {}}
    arc_job = dataclasses.replace(job, epoch=ctx["epoch"], burns=group, calibration=None, detection=None)
    vm, vres = predict(arc_job, problem, sol, ctx, tracking, sel, unseen_bias="mean")
    return {**what, "count": int(vres.size), "passes": int(np.unique(vm.arc).size),
            "rms_m": float(np.sqrt(np.mean(vres ** 2))), "max_abs_m": float(np.max(np.abs(vres))),
            "stations": residual_statistics(vres, np.asarray(vm.other), np.asarray(vm.arc),
                                            np.zeros(vres.size, bool))["stations"]}


def _across(job, group, problem, sol, ctx, tracking, J, traj, scale, t_star, hi, held) -> dict:
    """The across arc's burns (dv, scaled sigmas, correlations), its net velocity change at t*, the
    along-track orbit change the burns make, and the prediction of the held-out ranges."""
    cov = np.asarray(sol.covariance) * scale ** 2
    names = [f"{b['name']}.dv{i}" for b in group for i in range(3)]
    idx = [sol.names.index(n) for n in names]
    C = cov[np.ix_(idx, idx)]
    sd = np.sqrt(np.diag(C))
    corr = C / np.outer(sd, sd)
    burns = {}
    for k, b in enumerate(group):
        s = slice(3 * k, 3 * k + 3)
        burns[b["name"]] = {"dv_rtn_m_s": [float(sol.values[i]) for i in idx[s]], "sigma_m_s": sd[s].tolist(),
                            "correlation": corr[s, s].tolist()}
    pairs = _pairs(group, np.asarray(sol.covariance)[np.ix_(idx, idx)], [b["dv_sigma_m_s"] for b in group])
    x = np.asarray(sol.values)
    x_star = traj.state(np.array([t_star - ctx["epoch"]]))[0]
    R = rtn_matrix(x_star[:3], x_star[3:])
    dv_net = R @ (J[3:, idx] @ x[idx])
    C_net = R @ J[3:, idx] @ C @ J[3:, idx].T @ R.T
    # the along-track change of the orbit the burns make: the partials times the dv, over the arc
    t_grid = np.linspace(0.0, problem.t_end, 400)
    P = traj.measurement_partials(np.repeat(t_grid, 6), np.tile(np.eye(6), (t_grid.size, 1)))
    dx = np.einsum("nij,nj->ni", P.reshape(t_grid.size, 6, -1)[:, :, idx], np.broadcast_to(x[idx], (t_grid.size, len(idx))))
    st = traj.state(t_grid)
    along = np.einsum("nj,nj->n", np.asarray(rtn_matrix(st[:, :3], st[:, 3:]))[:, 1, :], dx[:, :3])
    out = {"burns": burns, "pairs": pairs, "net_dv_rtn_m_s": dv_net.tolist(), "net_dv_cov": C_net.tolist(),
           "along_track_change": {"hours": ((t_grid + (ctx["epoch"] - t_star)) / 3600.0).tolist(),
                                  "m": along.tolist()}}
    hold = job.calibration["holdout_hours"]
    out["held_out"] = _predicted(job, group, problem, sol, ctx, tracking, held,
                                 {"every": job.calibration["holdout_every"]})
    out["beyond"] = _predicted(job, group, problem, sol, ctx, tracking, tracking.between(hi, hi + hold * 3600.0),
                               {"hours": hold})
    return out


def separability(job, group, tracking) -> list:
    """Per pair of the group's burns: the largest correlation of their velocity-change estimates and
    each one's formal sigmas (measurement sigmas unscaled), from the across arc's normal equations at
    the a-priori orbit (one variational propagation, no fit): how well the data tell the burns apart,
    known before any arc is fitted.  Two along-track burns an orbit apart correlate at 0.99 and are
    still each determined to a few hundredths of a mm/s; the sigmas, not the correlation, decide."""
    spans, _ = _spans(group, job.calibration)
    lo, hi = spans["across"]
    arc_job = dataclasses.replace(job, epoch=lo, fit_from=lo, fit_until=hi, burns=group, validate=None,
                                  ablation=False, calibration=None, detection=None)
    problem, _, _ = fit(arc_job, tracking, solve_it=False)
    traj = problem.propagate(variational=True)
    _, A = problem.predict(traj, np.arange(len(problem.measurements)))
    w = 1.0 / problem.measurements.sigma ** 2
    prior = np.where(np.isfinite(problem.sigma0), 1.0 / problem.sigma0 ** 2, 0.0)
    N = A.T @ (A * w[:, None]) + np.diag(prior)
    _, C, _ = solve_normal(N, np.zeros(N.shape[0]), problem.names, covariance=True)
    idx = [problem.names.index(f"{b['name']}.dv{i}") for b in group for i in range(3)]
    return _pairs(group, C[np.ix_(idx, idx)], [b["dv_sigma_m_s"] for b in group])


def _pairs(group, Cb, apriori):
    """The pairs' correlations and formal sigmas from the covariance ``Cb`` of the group's dv components."""
    sd = np.sqrt(np.clip(np.diag(Cb), 0.0, None))
    corr = Cb / np.outer(np.where(sd > 0, sd, 1.0), np.where(sd > 0, sd, 1.0))
    out = []
    for a in range(len(group)):
        for c in range(a + 1, len(group)):
            block = np.abs(corr[3 * a:3 * a + 3, 3 * c:3 * c + 3])
            out.append({"burns": [group[a]["name"], group[c]["name"]], "max_abs_correlation": float(block.max()),
                        "sigma_m_s": [sd[3 * a:3 * a + 3].tolist(), sd[3 * c:3 * c + 3].tolist()],
                        "apriori_sigma_m_s": [list(apriori[a]), list(apriori[c])]})
    return out


def _refuse_inseparable(job, pairs):
    """Two burns the data cannot tell apart: a component (not held by a tighter a-priori) whose sigma
    exceeds ``calibration.separation_sigma_m_s``."""
    limit = job.calibration["separation_sigma_m_s"]
    for p in pairs:
        for name, sd, ap in zip(p["burns"], p["sigma_m_s"], p["apriori_sigma_m_s"]):
            worst = max((s for s, a in zip(sd, ap) if a > limit), default=0.0)
            if worst > limit:
                a, b = p["burns"]
                raise JobError(f"{job.path}: burns '{a}' and '{b}' are closer than the data can separate ('{name}' "
                               f"determined to {worst * 1e3:.2f} mm/s > calibration.separation_sigma_m_s = "
                               f"{limit * 1e3:.2f} mm/s; their estimates correlate at {p['max_abs_correlation']:.3f})")


def calibration_tasks(job, tracking):
    """(the groups, their tasks, the undetermined groups): a group one of whose sides has fewer than
    ``min_passes`` passes is undetermined (no tasks, no number)."""
    cal = job.calibration
    groups = burn_groups(job.burns, cal["group_hours"])
    first, last = tracking.epoch_at(tracking.seconds.min()), tracking.epoch_at(tracking.seconds.max())
    for b in job.burns:
        if b["time"] < first or last < b["time"]:
            raise JobError(f"{job.path}: burn '{b['name']}' at {b['time'].iso('UTC', 0)} is outside the data "
                           f"({first.iso('UTC', 0)} to {last.iso('UTC', 0)})")
    tasks, undetermined = [], {}
    for g in groups:
        spans, _ = _spans(g, cal)
        names = "+".join(b["name"] for b in g)
        short = [(side, n) for side in ("pre", "post") if (n := _passes_between(tracking, *spans[side])) < cal["min_passes"]]
        if short:
            undetermined[names] = "; ".join(f"{n} passes {'before' if side == 'pre' else 'after'} the burn"
                                            f"{'s' if len(g) > 1 else ''} (at least {cal['min_passes']} needed)"
                                            for side, n in short)
            continue
        if len(g) > 1:
            _refuse_inseparable(job, separability(job, g, tracking))
        # heaviest first balances the workers: an arc costs about its length, and the no-burn
        # baseline iterates longest (it cannot fit)
        tasks += [Task(f"{names}:{role}", calibration_arc, (job, role, g, tracking),
                       weight=_ARC_WEIGHT[role] * (cal["before_days"] + cal["after_days"]))
                  for role in ROLES]
    return groups, tasks, undetermined


def _check_group(job, group, arcs) -> dict:
    """The group's table: per burn the across estimate, and the net velocity change three ways."""
    across, pre, post = arcs["across"], arcs["pre"], arcs["post"]
    _refuse_inseparable(job, across["pairs"])
    xa, xb = np.array(pre["state_at_t_star"]["x"]), np.array(post["state_at_t_star"]["x"])
    R = rtn_matrix(xa[:3], xa[3:])
    dv_pp = R @ (xb[3:] - xa[3:])
    dr_pp = R @ (xb[:3] - xa[:3])
    C_pp = R @ (np.array(pre["state_at_t_star"]["cov"])[3:, 3:] + np.array(post["state_at_t_star"]["cov"])[3:, 3:]) @ R.T
    dv_ac, C_ac = np.array(across["net_dv_rtn_m_s"]), np.array(across["net_dv_cov"])
    diff = dv_ac - dv_pp
    S = C_pp + C_ac
    sig = np.sqrt(np.diag(S))
    return {"burns": [b["name"] for b in group], "t_star": _end(group[-1]).iso("UTC", 3),
            "net_dv_across_m_s": dv_ac.tolist(), "net_dv_across_sigma_m_s": np.sqrt(np.diag(C_ac)).tolist(),
            "net_dv_pre_post_m_s": dv_pp.tolist(), "net_dv_pre_post_sigma_m_s": np.sqrt(np.diag(C_pp)).tolist(),
            "position_gap_pre_post_m": dr_pp.tolist(),
            "difference_m_s": diff.tolist(), "difference_sigmas": (np.abs(diff) / sig).tolist(),
            "agree_within_sigmas": bool(np.all(np.abs(diff) <= 3.0 * sig)),
            "rms_m": {r: arcs[r]["rms_m"] for r in ROLES}, "held_out": across["held_out"], "beyond": across["beyond"]}


def calibrate(job, tracking, runner, progress, extra=()) -> dict:
    """Every group's four fits (through ``runner``) and the calibration's tables; ``extra``: further
    tasks run in the same batch (the detection's windows, so that no worker waits for the last arc),
    whose results come back under ``"extra"``."""
    groups, tasks, undetermined = calibration_tasks(job, tracking)
    extra = list(extra)
    results = runner.run(tasks + extra, progress, unit="fit", desc="calibration arcs"
                         + (" and detection windows" if extra else ""), on_error="return")
    failed = [r for r in results[:len(tasks)] if isinstance(r, TaskFailure)]
    if failed:
        raise TaskError(f"{failed[0].key}: {failed[0].error}")
    results, extra_results = results[:len(tasks)], results[len(tasks):]
    by = {}
    for task, r in zip(tasks, results):
        names, role = task.key.rsplit(":", 1)
        by.setdefault(names, {})[role] = r
    out = {"groups": [], "burns": {}, "undetermined": undetermined, "arcs": {}, "extra": extra_results}
    for g in groups:
        names = "+".join(b["name"] for b in g)
        if names in undetermined:
            for b in g:
                out["burns"][b["name"]] = {"time": b["time"].iso("UTC", 3), "duration_s": b["duration_s"],
                                           "determined": False, "reason": undetermined[names]}
            continue
        arcs = by[names]
        if not arcs["across"]["converged"]:
            # no number from an arc that did not converge: the burns are reported undetermined
            reason = f"the across arc did not converge ({arcs['across']['message']})"
            out["undetermined"][names] = reason
            for b in g:
                out["burns"][b["name"]] = {"time": b["time"].iso("UTC", 3), "duration_s": b["duration_s"],
                                           "determined": False, "reason": reason}
            out["arcs"][names] = arcs
            continue
        out["groups"].append(_check_group(job, g, arcs))
        for b in g:
            out["burns"][b["name"]] = {"time": b["time"].iso("UTC", 3), "duration_s": b["duration_s"],
                                       "determined": True, "group": names, **arcs["across"]["burns"][b["name"]]}
        out["arcs"][names] = arcs
    return out
