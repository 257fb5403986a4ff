"""How a fit is checked: its residuals per station and pass, the prediction of ranges it did not fit
(the held-out passes, another file), the fitted orbit against the CPF prediction, and the ablation
(the fit again with each correction switched off)."""
from __future__ import annotations

import math

import numpy as np

from measurements.ilrs import read_cpf
from models.frames import rtn_matrix

from ..study.schema import JobError
from .fitting import fit
from .model import modifiers
from .readers import measurements_of, station_objects

__all__ = ["residual_statistics", "residual_scale", "predict", "cpf_comparison", "ablation_row", "ABLATION"]

#: the corrections the ablation switches off one at a time
ABLATION = (("troposphere", ("measurement", "troposphere", "none")),
            ("station tides", ("measurement", "station_tides", False)),
            ("relativity (Shapiro delay and Schwarzschild term)", None),
            ("centre of mass", ("measurement", "centre_of_mass", False)),
            ("SRP", ("force_model", "srp", False)),
            ("solid Earth tides on the orbit", ("force_model", "solid_tides", False)))


def residual_scale(sol) -> float:
    """The factor that scales a fit's formal sigmas by its residuals: sqrt(chi^2 / (n - p)) of the
    rows it kept."""
    keep = ~np.asarray(sol.edited, bool)
    z = np.asarray(sol.postfit)[keep] / np.asarray(sol.row_sigma)[keep]
    dof = max(int(keep.sum()) - len(sol.names), 1)
    return float(np.sqrt(np.sum(z ** 2) / dof)) if z.size else float("nan")


def residual_statistics(res, station, passes, edited):
    keep = ~edited
    out = {"rms_m": float(np.sqrt(np.mean(res[keep] ** 2))) if keep.any() else math.nan,
           "count": int(res.size), "edited": int(edited.sum()), "stations": {}, "passes": {}}
    for code in sorted(set(station)):
        j = (station == code) & keep
        # a station whose every range was edited has no statistics (None, never NaN: solution.json stays JSON)
        out["stations"][code] = {"count": int((station == code).sum()), "edited": int(((station == code) & edited).sum()),
                                 "rms_m": float(np.sqrt(np.mean(res[j] ** 2))) if j.any() else None,
                                 "mean_m": float(np.mean(res[j])) if j.any() else None}
    for k in sorted(set(passes)):
        j = (passes == k) & keep
        if j.any():
            out["passes"][str(int(k))] = {"station": str(station[passes == k][0]), "count": int((passes == k).sum()),
                                          "rms_m": float(np.sqrt(np.mean(res[j] ** 2))), "mean_m": float(np.mean(res[j]))}
    return out


def predict(job, problem, sol, ctx, tracking, select=None, traj=None, unseen_bias="zero"):
    """Residuals of ``tracking``'s ranges (``select``) computed from the fitted orbit and parameters,
    without fitting them: the fitted biases of the stations the fit saw; for others zero, or with
    ``unseen_bias="mean"`` the mean of the fitted ones (the part common to every station is the
    satellite's: its reflector's signature).  ``traj``: the fitted orbit, used when it covers the
    ranges (else propagated anew)."""
    from models.propagation import Propagator
    from od.estimation import Problem
    epoch = ctx["epoch"]
    meas = measurements_of(tracking, epoch, job.sigma_m, job.sat["name"], select)
    if (meas.t < 0).any():
        raise JobError("the validation file starts before the fit epoch")
    problem.set_values(sol.values)
    x, _ = problem.cartesian(np.asarray(sol.values))
    sta = station_objects(tracking.stations, tracking.station, tracking.epoch_at(tracking.seconds.min()))
    sta.update(ctx["stations"])
    t_end = float(meas.t.max()) + 60.0
    vprob = Problem(problem.model, x, meas, stations=sta, slr_bias_sigma=1.0,
                    slr_modifiers=modifiers(job, tracking, epoch, ctx["ephemeris"]), t_end=t_end)
    fitted = [float(v) for n, v in zip(sol.names, sol.values) if n.startswith("slr_bias[")]
    for name, p in zip(vprob.names, vprob.parameters):
        if name in sol.names:
            p.value = float(sol.values[sol.names.index(name)])
        elif unseen_bias == "mean" and name.startswith("slr_bias[") and fitted:
            p.value = float(np.mean(fitted))
    if traj is None or max(traj.span) < float(meas.t.max()) + 1.0:
        traj = Propagator(problem.model, method="dop853").propagate(x, t_end)
    computed, _ = vprob.predict(traj, np.arange(len(vprob.measurements)), partials=False)
    res = vprob.measurements.value - computed
    return vprob.measurements, res


def cpf_comparison(job, sol, ctx, traj):
    """Fitted orbit minus the CPF, RTN of the fitted orbit, where the CPF and the fit arc overlap."""
    if "cpf" not in job.apriori:
        return None
    cpf = read_cpf(job.apriori["cpf"])
    t = (cpf.epoch - ctx["epoch"]) + cpf.t
    lo, hi = sorted(traj.span)
    keep = (t >= lo) & (t <= hi)
    t = t[keep]
    if t.size == 0:                                   # the prediction and the fitted arc do not overlap
        return None
    xs = traj.state(t)
    rot = ctx["rotation"]
    d = np.empty((t.size, 3))
    for k, tk in enumerate(t):
        M = rot.matrix(float(tk))
        r_cpf = M.T @ cpf.r_itrf[keep][k]
        d[k] = xs[k, :3] - r_cpf
    R = rtn_matrix(xs[:, :3], xs[:, 3:])
    rtn = np.einsum("nij,nj->ni", R, d)
    return t, rtn


def ablation_row(job, label, change, progress=None) -> dict:
    """The fit again without one correction (a task): its residual RMS."""
    forces, corr = dict(job.forces), dict(job.corrections)
    if change is None:
        forces["relativity"] = False
        corr["shapiro"] = False
    elif change[0] == "force_model":
        forces[change[1]] = change[2]
    else:
        corr[change[1]] = change[2]
    problem, sol, ctx = fit(job, None, forces, corr)
    edited = np.asarray(sol.edited, bool) if sol.edited is not None else np.zeros(len(sol.postfit), bool)
    res = np.asarray(sol.postfit)
    return {"without": label, "rms_m": float(np.sqrt(np.mean(res[~edited] ** 2))),
            "rms_all_m": float(np.sqrt(np.mean(res ** 2))), "edited": int(edited.sum()), "converged": bool(sol.converged)}
