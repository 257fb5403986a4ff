"""The nominal stage: a batch least-squares fit of the true ephemeris with a smaller, different field (GRM §3.3).

Estimated: the epoch state and the job's coefficients -- the zonals J2, J3 and C, S of degrees m
and m+1 at each resonant order m (Table 2.5's adjusted GEM10B; here JGM3 36x36 with Table 2.5's
GM and a_e).  The observations are the true positions every ``observation_step`` seconds, with
unit weight; the partials come from the variational equations of the compiled fixed-step
integrator (state transition matrix and Stokes-coefficient sensitivities, integrated with the
orbit).  The first iterations run on the shorter arcs of ``arc_days`` (the along-track error of
an unfitted 32-day arc is far outside the linear range), then the whole arc until the position
correction and the residual RMS settle; a fit that does not settle within ``max_iterations``
says so and returns its last iterate.

Satellite 1 is fitted first; satellite 2 is then fitted with satellite 1's adjusted field
(state only), as the study did.  A fit of satellite 1 without the resonant terms (state, J2, J3)
shows why the study needed them.
"""
from __future__ import annotations

import math

import numpy as np

from models.forces import EarthGravity, ForceModel
from models.frames import rtn_matrix
from models.propagation import UniformTrajectory
from od.estimation.ephemeris_fit import EphemerisFit, EphemerisProblem

from ..study import Task
from ..study.ephemeris_files import read_ephemeris_parquet, write_ephemeris_parquet
from .job import MISSION
from .truth import load_truth

def fit_orbit(job, truth, k, field, coefficients, progress=None):
    """Fit satellite k's true ephemeris (``truth``: its UniformTrajectory) with ``field``, estimating the
    epoch state and ``coefficients`` (:class:`od.estimation.EphemerisFit`: the study's compiled
    integrator, the first iterations on the job's shorter ``arc_days``).  Returns a dict: state,
    coefficient estimates and sigmas, the iteration log, converged (computed), the adjusted field."""
    sat = job.satellites[k]
    model = ForceModel([EarthGravity(field, estimate=coefficients)], job.rotation())
    grav = model.components[0]
    problem = EphemerisProblem(model, truth.state(0.0).copy(), truth, job.duration, job.fit_step, job.order,
                               sat.reference, job.observation_step)
    sol = EphemerisFit(problem, [d * 86400.0 for d in job.arc_days], job.max_iterations, progress).solve()
    values, sigmas = sol.values_of(grav.parameters), np.sqrt(np.clip(np.diag(sol.covariance_of(grav.parameters)), 0,
                                                                              None))
    return {"satellite": sat.name, "x0": sol.values[:6].tolist(), "converged": sol.converged,
            "iterations": sol.iterations, "rms_m": sol.iterations[-1]["rms_m"], "coefficients": [
                {"name": p.name, "kind": c[0], "n": c[1], "m": c[2],
                 "start": float((field.C if c[0] == "C" else field.S)[c[1], c[2]]), "estimate": float(v),
                 "sigma": float(s)} for p, c, v, s in zip(grav.parameters, coefficients, values, sigmas)],
            "field": grav.field}


def nominal_ephemeris(job, k, field, x0, progress=None):
    """Satellite k's nominal orbit at the study's step over the whole arc."""
    return job.orbit(k, field, x0, progress=progress)[0]


def rtn_differences(truth, orbit):
    """True minus ``orbit`` position in the true orbit's radial, along-track, cross-track frame at the
    orbit's nodes, (n, 3) [m]."""
    xt = truth.state(orbit.t)
    R = rtn_matrix(xt[:, :3], xt[:, 3:])
    return np.einsum("nij,nj->ni", R, xt[:, :3] - orbit.x[:, :3])


def rtn_summary(d):
    out = {}
    for i, c in enumerate(("radial", "along", "cross")):
        out[c] = {"min_m": float(d[:, i].min()), "max_m": float(d[:, i].max()), "rms_m": float(np.sqrt(np.mean(d[:, i] ** 2))),
                  "within_requirement": bool(np.abs(d[:, i]).max() <= MISSION[c])}
    return out


def truth_coefficients(job, coefficients):
    """The truth field's values of ``coefficients``, rescaled to the nominal field's GM and radius."""
    tf = job.truth.load()
    nf = job.nominal_field()
    out = []
    for kind, n, m in coefficients:
        v = (tf.C if kind == "C" else tf.S)[n, m] if n <= tf.degree else 0.0
        out.append(float(v * (tf.gm / nf.gm) * (tf.radius / nf.radius) ** n))
    return out


def _days(progress):
    return (lambda t: progress(t / 86400.0)) if progress is not None else None


def _fit_task(job, truth_folder, k, resonant, field=None, coefficients=None, progress=None):
    truth = load_truth(job, truth_folder)[k]
    field = field if field is not None else job.nominal_field(resonant)
    coefficients = job.fit_coefficients(resonant) if coefficients is None else coefficients
    return fit_orbit(job, truth, k, field, coefficients, _days(progress))


def _ephemeris_task(job, truth_folder, k, field, x0, folder, label, progress=None):
    truth = load_truth(job, truth_folder)[k]
    nom = nominal_ephemeris(job, k, field, x0, _days(progress))
    name = job.satellites[k].name
    write_ephemeris_parquet(folder / f"{name}{label}.parquet", nom.t, nom.x, nom.a,
                            {"object": name, "epoch_utc": job.epoch.iso("UTC"), "field": field.name,
                             "step_s": job.step, "kind": "nominal orbit" + label})
    d = rtn_differences(truth, nom)
    np.save(folder / f"{name}{label}_rtn.npy", d.astype(np.float32))
    return rtn_summary(d)


def nominal_stage(job, ctx) -> dict:
    """Satellite 1's fit (and the fit without the resonant terms, side by side), satellite 2's fit with
    satellite 1's adjusted field, then the nominal ephemerides, as tasks of the study's runner."""
    truth_folder, folder = ctx.input("truth"), ctx.path
    coeffs = job.fit_coefficients(True)
    size = sum(d for d in job.arc_days if d * 86400.0 < job.duration) + job.max_iterations * job.duration / 86400.0
    tasks = [Task("nominal fit satellite 1", _fit_task, (job, truth_folder, 0, True), size=size)]
    if job.compare_without_resonant:
        tasks.append(Task("fit without resonant terms", _fit_task, (job, truth_folder, 0, False), size=size))
    fits = ctx.runner.run(tasks, ctx.progress, unit="day", desc="grm nominal fits")
    fit1 = fits[0]
    fit2 = _fit_task(job, truth_folder, 1, True, fit1["field"], [])
    days = job.duration / 86400.0
    eph = [Task("ephemeris 1", _ephemeris_task, (job, truth_folder, 0, fit1["field"], fit1["x0"], folder, ""), size=days),
           Task("ephemeris 2", _ephemeris_task, (job, truth_folder, 1, fit1["field"], fit2["x0"], folder, ""), size=days)]
    if job.compare_without_resonant:
        eph.append(Task("ephemeris without resonant", _ephemeris_task,
                        (job, truth_folder, 0, fits[1]["field"], fits[1]["x0"], folder, "_no_resonant"), size=days))
    rtn = ctx.runner.run(eph, ctx.progress, unit="day", desc="grm nominal orbits")
    truth_vals = truth_coefficients(job, coeffs)
    for c, tv in zip(fit1["coefficients"], truth_vals):
        c["truth"] = tv
    results = {"satellite_1": {k: v for k, v in fit1.items() if k != "field"},
               "satellite_2": {k: v for k, v in fit2.items() if k != "field"},
               "rtn": {job.satellites[0].name: rtn[0], job.satellites[1].name: rtn[1]},
               "field": fit1["field"].name, "fit_step_s": job.fit_step, "observation_step_s": job.observation_step}
    if job.compare_without_resonant:
        results["without_resonant"] = {k: v for k, v in fits[1].items() if k != "field"}
        results["rtn"]["without_resonant"] = rtn[2]
    np.savez(folder / "adjusted_field.npz", C=fit1["field"].C, S=fit1["field"].S, gm=fit1["field"].gm,
             radius=fit1["field"].radius)
    from .figures import rtn_plots
    rtn_plots(job, folder)
    return results


def load_nominal(job, folder):
    """The two nominal trajectories from the nominal stage's folder."""
    out = []
    for s in job.satellites:
        t, x, a, _ = read_ephemeris_parquet(folder / f"{s.name}.parquet")
        out.append(UniformTrajectory(t, x, a, job.epoch))
    return out


def adjusted_field(job, folder):
    from models.gravity import GravityField
    z = np.load(folder / "adjusted_field.npz")
    base = job.nominal_field(True)
    return GravityField(float(z["gm"]), float(z["radius"]), z["C"], z["S"], base.degree, base.order,
                        base.name + " (adjusted to the truth)", base.tide_system, None)


def report_section(job, res):
    n1, n2 = job.satellites[0].name, job.satellites[1].name
    s1 = res["satellite_1"]
    out = ["## Nominal orbits (§3.3-3.4, Table 2.5)", "",
           f"Field: {res['field']}; fit of the true positions every {res['observation_step_s']:g} s with the orbit "
           f"integrated at {res['fit_step_s']:g} s; {len(s1['coefficients'])} coefficients and the epoch state.", ""]
    for key, label in (("satellite_1", n1), ("satellite_2", n2), ("without_resonant", f"{n1} without resonant terms")):
        if key in res:
            f = res[key]
            last = f["iterations"][-1]
            out.append(f"- {label}: {'converged' if f['converged'] else 'NOT converged'} after "
                       f"{len(f['iterations'])} iterations, position RMS {f['rms_m']:.2f} m "
                       f"(last arc {last['arc_days']:.1f} d)")
    out += ["", "True minus nominal, RTN (study §3.4: radial ±55 m, along-track ±200-250 m, cross-track ±55 m; "
            "requirement 100 m radial, 300 m along and cross):", "",
            "| orbit | radial min/max [m] | along min/max [m] | cross min/max [m] | within requirement |",
            "|---|---|---|---|---|"]
    for name, r in res["rtn"].items():
        ok = all(r[c]["within_requirement"] for c in ("radial", "along", "cross"))
        out.append(f"| {name} | {r['radial']['min_m']:+.1f} / {r['radial']['max_m']:+.1f} | "
                   f"{r['along']['min_m']:+.1f} / {r['along']['max_m']:+.1f} | "
                   f"{r['cross']['min_m']:+.1f} / {r['cross']['max_m']:+.1f} | {'yes' if ok else 'no'} |")
    out += ["", "Adjusted coefficients (fully normalised, Table 2.5 constants; truth = the truth field rescaled to them):", "",
            "| coefficient | start | estimate | sigma | truth |", "|---|---|---|---|---|"]
    for c in s1["coefficients"]:
        out.append(f"| {c['kind']}{c['n']},{c['m']} | {c['start']:.4e} | {c['estimate']:.4e} | {c['sigma']:.1e} | "
                   f"{c.get('truth', math.nan):.4e} |")
    out += ["", "![radial](nominal/fig3_1_radial.png)", "![along](nominal/fig3_2_along.png)",
            "![cross](nominal/fig3_3_cross.png)", "![no resonant](nominal/rtn_without_resonant.png)", ""]
    return out
