"""The fit stage: fit, residuals per station and pass, the orbit (CCSDS OEM), the CPF comparison, the
prediction of held-out ranges, the ablation (its refits as tasks of the study's runner);
``solution.json``, ``residuals.csv``, ``report.md`` and the figures."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from measurements.ilrs import read_cpf
from measurements.modifiers import MendesPavlis
from models.files import atomic_write_text, write_json
from models.propagation import Propagator

from ..study import Task
from ..study.ephemeris_files import epoch_covariance, write_oem
from .figures import fit_figures
from .fitting import fit
from .readers import read_tracking
from .report import fit_report
from .validation import ABLATION, ablation_row, cpf_comparison, predict, residual_scale, residual_statistics

__all__ = ["fit_stage"]


def _outline(job, problem, sol, ctx, stats) -> dict:
    m = problem.measurements
    sig = np.sqrt(np.clip(np.diag(np.asarray(sol.covariance)), 0, None))
    scale = residual_scale(sol)                 # the formal sigmas scaled by the residuals
    return {"job": str(job.path), "estimator": sol.estimator, "converged": bool(sol.converged), "message": sol.message,
            "epoch": ctx["epoch"].iso("UTC", 3), "fit_seconds": ctx["seconds"], "iterations": len(sol.iterations),
            "ranges_fitted": int(len(m)), "ranges_in_files": int(ctx["tracking"].tof.size),
            "parameters": {n: {"value": float(v), "sigma": float(s), "sigma_scaled": float(s * scale)}
                           for n, v, s in zip(sol.names, sol.values, sig)},
            "residual_scale": scale,
            "residuals": stats, "force_model": job.forces, "corrections": job.corrections,
            "meteo_fallback_passes": sorted(next((mod.fallback_arcs for mod in problem.modifiers
                                                  if isinstance(mod, MendesPavlis)), set()))}


def _cpf_summary(job, ctx, cmp_) -> dict:
    t, rtn = cmp_
    cpf = read_cpf(job.apriori["cpf"])
    t_cpf_mid = (cpf.epoch - ctx["epoch"]) + float(cpf.t[cpf.t.size // 2])
    k = int(np.argmin(np.abs(t - t_cpf_mid)))
    return {"rms_m": [float(np.sqrt(np.mean(rtn[:, i] ** 2))) for i in range(3)],
            "rms_3d_m": float(np.sqrt(np.mean(np.sum(rtn ** 2, axis=1)))),
            "max_3d_m": float(np.max(np.linalg.norm(rtn, axis=1))), "at_cpf_middle_m": float(np.linalg.norm(rtn[k]))}


def _write_residuals(path, m, res, edited, epoch):
    lines = ["time_utc,station,pass,observed_m,computed_m,residual_m,edited"]
    for i in range(len(m)):
        e = epoch + float(m.t[i])
        lines.append(f"{e.iso('UTC', 6)},{m.other[i]},{int(m.arc[i])},{m.value[i]:.4f},{m.value[i] - res[i]:.4f},"
                     f"{res[i]:.4f},{int(edited[i])}")
    atomic_write_text(path, "\n".join(lines) + "\n")


def _validation(job, problem, sol, ctx, traj) -> dict:
    """The ranges of ``fit.validate`` predicted from the fitted orbit (the held-out part of the arc when
    it is one of the fitted files and ``fit.fit_until`` is set)."""
    validate = job.validate
    vt = read_tracking([validate], ctx["tracking"].stations, job.sat["name"])
    sel = None
    if job.fit_until is not None and Path(validate).resolve() in [Path(f).resolve() for f in job.files]:
        sel = vt.between(job.fit_until, None)
    vm, vres = predict(job, problem, sol, ctx, vt, sel, traj)
    return {"file": str(validate), "count": int(vres.size), "rms_m": float(np.sqrt(np.mean(vres ** 2))),
            "stations": residual_statistics(vres, np.asarray(vm.other), np.asarray(vm.arc),
                                            np.zeros(vres.size, bool))["stations"]}


def _station_apart(m, res) -> str:
    """The station with the largest residuals (all its ranges, edited ones too) against the others':
    the words added to a fit's not-converged message, to point at coordinates or eccentricities."""
    codes, r = np.asarray(m.other).astype(str), np.asarray(res, float)
    rms = {c: float(np.sqrt(np.nanmean(r[codes == c] ** 2))) for c in np.unique(codes) if np.isfinite(r[codes == c]).any()}
    if len(rms) < 2:
        return ""
    worst = max(rms, key=rms.get)
    rest = [v for c, v in rms.items() if c != worst]
    return (f"; the largest residuals are station {worst}'s, {rms[worst]:.3g} m RMS (the other stations "
            f"{min(rest):.3g} to {max(rest):.3g} m)")


def fit_stage(job, ctx) -> dict:
    """Fit the job's tracking and write every output into the stage folder; returns ``solution.json``."""
    folder = ctx.path
    ctx.progress.say(f"od fit {job.name}: reading the tracking and fitting ({job.estimator})")
    problem, sol, fctx = fit(job, say=ctx.progress.say)
    m = problem.measurements
    edited = np.asarray(sol.edited, bool) if sol.edited is not None else np.zeros(len(m), bool)
    res = np.asarray(sol.postfit)
    stats = residual_statistics(res, np.asarray(m.other), np.asarray(m.arc), edited)
    x, _ = problem.cartesian(np.asarray(sol.values))
    # the orbit over the fitted ranges (held-out ranges further on are predicted by their own propagation)
    t_last = float(np.max(m.t)) + 600.0
    traj = Propagator(problem.model, method="dop853").propagate(x, t_last)
    out = _outline(job, problem, sol, fctx, stats)
    if not sol.converged:
        out["message"] += _station_apart(m, res)
    if "phase_search" in fctx["apriori"]:
        out["apriori_phase_search"] = dict(fctx["apriori"]["phase_search"])
    if job.estimator == "ekf":
        # the smoothed states fit the ranges with the filter's process noise; the orbit written
        # (propagated from the smoothed epoch state) is judged on the same ranges too
        out["ekf_passes"] = sol.iterations
        _, ores = predict(job, problem, sol, fctx, fctx["tracking"], fctx["used"], traj)
        out["orbit_residual_rms_m"] = float(np.sqrt(np.mean(ores[~edited] ** 2)))
    cmp_ = cpf_comparison(job, sol, fctx, traj)
    if cmp_ is not None:
        out["cpf"] = _cpf_summary(job, fctx, cmp_)
    _write_residuals(folder / "residuals.csv", m, res, edited, fctx["epoch"])
    tt = np.arange(0.0, t_last, job.oem_step)
    write_oem(folder / "orbit.oem", fctx["epoch"], tt, traj.state(tt), job.sat["name"],
              comments=[f"od fit {job.name}: {len(m)} laser ranges, RMS {stats['rms_m'] * 100:.2f} cm",
                        "covariance: the fit's formal state covariance at its epoch"],
              covariance=epoch_covariance(sol, tt))
    if job.validate is not None:
        out["validation"] = _validation(job, problem, sol, fctx, traj)
    if job.ablation:
        ctx.progress.say(f"od fit {job.name}: the ablation, {len(ABLATION)} refits")
        out["ablation"] = ctx.runner.run([Task(label, ablation_row, (job, label, change)) for label, change in ABLATION],
                                         ctx.progress, unit="fit", desc="ablation")
    fit_figures(folder, m, res, edited, cmp_, fctx)
    write_json(folder / "solution.json", out)
    fit_report(job, out).write(folder / "report.md")
    return out
