"""The recovery stage: Stokes-coefficient corrections to the nominal field from SST range-rates (GRM §3.5).

"It is anticipated that the difference between the nominal and true measurements would be used
to recover the true geopotential field."  The observations are the truth's integrated one-way
Doppler range-rates over 8 s (the mean of two consecutive 4 s rates of the SST stage) every
``observation_step`` seconds, with white noise of ``sst.noise_um_s``.  The model is the pair of
nominal orbits with the adjusted nominal field; estimated are corrections to every coefficient
of degrees 2..``degree`` (all orders), to the resonant coefficients above it, and to both epoch
states (a-priori sigma ``state_sigma_m``; SST alone fixes the pair's relative motion, not its
absolute position).

Computed observation = nominal geometric 8 s range-rate + the truth's light-time part
(one-way minus geometric), which the nominal and true pairs share to far below the noise.
Partials: d rate / d p = [e(t) . dS(t) - e(t-8) . dS(t-8)] / 8 with e the line-of-sight unit
vector and dS the difference of the two satellites' position sensitivities, integrated with
the orbits (variational equations of the compiled integrator, 6 x (6 + p) per satellite).

Normal equations: the sensitivities are never stored for the arc.  Both satellites are
integrated chunk by chunk (1024 steps); each chunk's observation rows (n_obs x (12 + p)) are
formed, added to N = A^T W A and b = A^T W r (BLAS syrk/gemv on the chunk), and dropped.
N is (12 + p)^2 doubles (15 MB for p = 1373); it is solved by Cholesky with the states'
a-priori information, and its inverse gives the formal sigmas.
"""
from __future__ import annotations

import json
import math
import time

import numpy as np
import scipy.linalg

from models.forces import EarthGravity, ForceModel
from models.gravity import GravityField
from models.propagation.fixed_abm import AbmIntegrator
from models.propagation.kernel import CompiledForces

from .nominal import adjusted_field, rtn_differences, truth_coefficients
from .sst import load_sst
from .truth import load_truth

CHUNK = 1024
RATE_SPAN = 8.0           #: s, integration time of the range-rates used (two 4 s Doppler counts)


def recovery_coefficients(job):
    """Every coefficient of degrees 2..D (C of orders 0..n, S of 1..n), then the resonant pairs above D."""
    D = job.recovery_degree
    out = []
    for n in range(2, D + 1):
        out.append(("C", n, 0))
        for m in range(1, n + 1):
            out += [("C", n, m), ("S", n, m)]
    if job.recovery_resonant:
        for m in job.resonant_orders:
            for n in (m, m + 1):
                if n > D:
                    out += [("C", n, m), ("S", n, m)]
    return out


def truth_values(job, coefficients):
    """The truth field's coefficients rescaled to the nominal field's GM and radius."""
    return np.array(truth_coefficients(job, coefficients))


def _observations(job, truth, sst, obs_t):
    """Truth 8 s one-way range-rate + noise, and the truth's light-time part (one-way minus geometric)."""
    h = job.step
    first = int(round(sst["t"][0] / h))
    i1 = np.round(obs_t / h).astype(np.int64) - first          # the 4 s count ending at t
    counts = int(round(RATE_SPAN / h))
    rate8 = np.mean([sst["rate"][i1 - j] for j in range(counts)], axis=0)
    xa1, xb1 = truth[0].state(obs_t), truth[1].state(obs_t)
    xa0, xb0 = truth[0].state(obs_t - RATE_SPAN), truth[1].state(obs_t - RATE_SPAN)
    geo = (np.linalg.norm(xa1[:, :3] - xb1[:, :3], axis=1) - np.linalg.norm(xa0[:, :3] - xb0[:, :3], axis=1)) / RATE_SPAN
    rng = np.random.default_rng(job.sst_seed)
    return rate8 + rng.normal(0.0, job.sst_noise, obs_t.size), rate8 - geo


def accumulate(job, field, x0s, coefficients, obs, lt, obs_t, progress=None):
    """One pass over the arc: N, b, r^T W r and the number of observations; and the pre-fit RMS."""
    models = [ForceModel([EarthGravity(field, estimate=coefficients)], job.rotation()) for _ in range(2)]
    p = len(coefficients)
    step = job.recovery_step
    n_steps = int(round(job.duration / step))
    integs = [AbmIntegrator(CompiledForces(m, 0.0, job.duration), x0, 0.0, step, job.order,
                            job.satellites[k].reference, params=m.components[0].parameters)
              for k, (m, x0) in enumerate(zip(models, x0s))]
    npar = 12 + p
    N = np.zeros((npar, npar))
    b = np.zeros(npar)
    rr = 0.0
    scale = np.concatenate([np.ones(3), np.full(3, 1e-3), np.ones(3), np.full(3, 1e-3), np.full(p, 1e-9)])
    w = 1.0 / job.sst_noise ** 2
    lag = int(round(RATE_SPAN / step))
    obs_index = {int(round(t / step)): i for i, t in enumerate(obs_t)}
    prev_g = prev_rho = None           # the last `lag` nodes of the previous chunk
    done = 0
    nobs = 0
    pre = []
    while done < n_steps:
        n = min(CHUNK, n_steps - done)
        ra, rb = integs[0].advance(n), integs[1].advance(n)
        d = ra.x[:, :3] - rb.x[:, :3]
        rho = np.linalg.norm(d, axis=1)
        e = d / rho[:, None]
        g = np.empty((rho.size, npar))
        g[:, 0:6] = np.einsum("ni,nij->nj", e, ra.X[:, :3, :6])
        g[:, 6:12] = -np.einsum("ni,nij->nj", e, rb.X[:, :3, :6])
        g[:, 12:] = np.einsum("ni,nij->nj", e, ra.X[:, :3, 6:] - rb.X[:, :3, 6:])
        g *= scale
        node = np.round(ra.t / step).astype(np.int64)
        if prev_g is not None:
            g_all = np.vstack([prev_g, g])
            rho_all = np.concatenate([prev_rho, rho])
            node_all = np.concatenate([node[0] - np.arange(len(prev_g), 0, -1), node])
        else:
            g_all, rho_all, node_all = g, rho, node
        sel = [j for j in range(lag, node_all.size) if int(node_all[j]) in obs_index]
        if sel:
            sel = np.array(sel)
            oi = np.array([obs_index[int(node_all[j])] for j in sel])
            A = (g_all[sel] - g_all[sel - lag]) / RATE_SPAN
            comp = (rho_all[sel] - rho_all[sel - lag]) / RATE_SPAN + lt[oi]
            r = obs[oi] - comp
            N += w * (A.T @ A)
            b += w * (A.T @ r)
            rr += w * float(r @ r)
            nobs += r.size
            pre.append(r)
        prev_g = g_all[-lag:].copy()
        prev_rho = rho_all[-lag:].copy()
        done += n
        if progress is not None:
            progress(done * step)
    pre = np.concatenate(pre)
    return N, b, rr, nobs, scale, float(np.sqrt(np.mean(pre ** 2)))


def recovered_field(base: GravityField, coefficients, values) -> GravityField:
    C, S = base.C.copy(), base.S.copy()
    for (kind, n, m), v in zip(coefficients, values):
        (C if kind == "C" else S)[n, m] = v
    return GravityField(base.gm, base.radius, C, S, base.degree, base.order, base.name + " + SST recovery",
                        base.tide_system, None)


def degree_errors(coefficients, values, truth, sigma=None):
    """Per degree n: sqrt(sum_m dC^2 + dS^2) of values - truth (and of the formal sigmas)."""
    degs = sorted({n for _, n, _ in coefficients})
    out = {}
    for n in degs:
        idx = [i for i, c in enumerate(coefficients) if c[1] == n]
        out[n] = {"error": float(np.sqrt(np.sum((values[idx] - truth[idx]) ** 2))),
                  "signal": float(np.sqrt(np.sum(truth[idx] ** 2))), "count": len(idx)}
        if sigma is not None:
            out[n]["formal"] = float(np.sqrt(np.sum(sigma[idx] ** 2)))
    return out


def _rtn(job, truth, field, x0s):
    """True minus orbit RTN differences (min, max, RMS per axis) at the recovery step for both satellites."""
    out = {}
    for k, x0 in enumerate(x0s):
        d = rtn_differences(truth[k], job.orbit(k, field, x0, step=job.recovery_step)[0])
        out[job.satellites[k].name] = {c: [float(d[:, i].min()), float(d[:, i].max()), float(np.sqrt(np.mean(d[:, i] ** 2)))]
                                       for i, c in enumerate(("radial", "along", "cross"))}
    return out


def solve_normal(N, b, prior):
    """(dx, covariance, condition number) of (N + diag(prior)) dx = b, Jacobi-equilibrated (the columns
    of coefficients of different degree and of the states differ by orders of magnitude) and Cholesky."""
    Na = N + np.diag(prior)
    d = 1.0 / np.sqrt(np.diag(Na))
    M = Na * d[:, None] * d[None, :]
    cf = scipy.linalg.cho_factor(M, lower=True, check_finite=True)
    dx = d * scipy.linalg.cho_solve(cf, d * b)
    Minv = scipy.linalg.cho_solve(cf, np.eye(M.shape[0]))
    ev = np.linalg.eigvalsh(M)
    return dx, Minv * d[:, None] * d[None, :], float(ev[-1] / ev[0])


def recover(job, truth, sst, base, x0s, folder, label, progress=None) -> dict:
    """One recovery experiment: observations from ``truth``/``sst``, model from ``base`` and ``x0s``."""
    t_start = time.perf_counter()
    coefficients = recovery_coefficients(job)
    tv = truth_values(job, coefficients)
    start = np.array([(base.C if k == "C" else base.S)[n, m] for k, n, m in coefficients])
    values = start.copy()
    step = job.recovery_observation_step
    obs_t = np.arange(step, job.duration + 1e-6, step)
    obs_t = obs_t[obs_t >= RATE_SPAN + job.step]
    obs, lt = _observations(job, truth, sst, obs_t)
    log = []
    field = base
    sigma = None
    prior = np.zeros(12 + len(coefficients))
    prior[:12] = 1.0 / job.recovery_state_sigma ** 2     # sigma S m and S/1000 m/s: 1/S^2 in the scaled units
    best = None                                           # (pre-fit RMS, values, x0s, field, sigma) of the best iterate
    diverged = False
    for it in range(max(job.recovery_iterations, 1)):
        t0 = time.perf_counter()
        N, b, rr, nobs, scale, pre_rms = accumulate(job, field, x0s, coefficients, obs, lt, obs_t, progress)
        t_acc = time.perf_counter() - t0
        if best is not None and pre_rms > best[0]:
            # the last update made the fit worse: keep the iterate before it and say so
            diverged = True
            log.append({"iteration": it + 1, "observations": nobs, "prefit_rms_um_s": pre_rms * 1e6,
                        "rejected": True, "seconds_accumulate": t_acc})
            _, values, x0s, field, sigma = best
            break
        best = (pre_rms, values.copy(), [x.copy() for x in x0s], field, sigma)
        t1 = time.perf_counter()
        dx, cov, cond = solve_normal(N, b, prior)
        t_solve = time.perf_counter() - t1
        post_chi2 = rr - 2 * float(b @ dx) + float(dx @ N @ dx)
        post_rms = math.sqrt(max(post_chi2, 0.0) / nobs) * job.sst_noise
        dxs = dx * scale
        x0s = [x0s[0] + dxs[0:6], x0s[1] + dxs[6:12]]
        values = values + dxs[12:]
        sigma = np.sqrt(np.clip(np.diag(cov), 0, None))[12:] * scale[12:]
        field = recovered_field(base, coefficients, values)
        log.append({"iteration": it + 1, "observations": nobs, "prefit_rms_um_s": pre_rms * 1e6,
                    "postfit_rms_um_s": post_rms * 1e6, "seconds_accumulate": t_acc, "seconds_solve": t_solve,
                    "condition_number": cond,
                    "state_corrections_m": [float(np.linalg.norm(dxs[0:3])), float(np.linalg.norm(dxs[6:9]))]})
    last = [e for e in log if not e.get("rejected")][-1]
    converged = (not diverged) and last["postfit_rms_um_s"] <= 2.0 * job.sst_noise * 1e6
    rtn_after = _rtn(job, truth, field, x0s)
    deg_rec = degree_errors(coefficients, values, tv, sigma)
    deg_nom = degree_errors(coefficients, start, tv)
    np.savez(folder / f"recovered_{label}.npz", coefficients=np.array([f"{k}{n},{m}" for k, n, m in coefficients]),
             start=start, estimate=values, sigma=sigma, truth=tv)
    from .figures import degree_plot
    degree_plot(job, deg_rec, deg_nom, folder / f"degree_errors_{label}.png", label)
    return {"iterations": log, "converged": converged, "diverged": diverged, "degree_errors_recovered": {str(k): v for k, v in deg_rec.items()},
            "degree_errors_nominal": {str(k): v for k, v in deg_nom.items()},
            "rtn_after": rtn_after, "seconds": time.perf_counter() - t_start}


def control_field(job) -> GravityField:
    """The truth field restricted to the recovery's coefficients (and its constants): a truth without
    omission error for the estimated set."""
    tf = job.truth.load()
    co = recovery_coefficients(job)
    top = max(n for _, n, _ in co)
    C = np.zeros((top + 1, top + 1))
    S = np.zeros((top + 1, top + 1))
    C[0, 0] = tf.C[0, 0]
    for k, n, m in co:
        if n <= tf.degree:
            (C if k == "C" else S)[n, m] = (tf.C if k == "C" else tf.S)[n, m]
    return GravityField(tf.gm, tf.radius, C, S, top, max(m for _, _, m in co), tf.name + " restricted to the recovery set",
                        tf.tide_system, None)


def _full_task(job, truth_folder, sst_folder, base, x0s, folder, progress=None):
    return recover(job, load_truth(job, truth_folder), load_sst(sst_folder), base, x0s, folder, "full", progress)


def _control_task(job, base, x0s, folder, progress=None):
    from .sst import sst_series
    field_ = control_field(job)
    trajs = [job.orbit(k, field_)[0] for k in range(len(job.satellites))]
    return recover(job, trajs, sst_series(job, trajs), base, x0s, folder, "control", progress)


def run_recovery(job, truth_folder, nominal_folder, sst_folder, folder, progress=None) -> dict:
    """The recovery against the full truth (its degrees above the estimated set alias into the estimate)
    and against a control truth restricted to the estimated set (the estimator alone), in parallel."""
    from .parallel import run_tasks
    t_start = time.perf_counter()
    nfig = json.loads((nominal_folder / "stage.json").read_text())["figures"]
    x0s = [np.array(nfig["satellite_1"]["x0"]), np.array(nfig["satellite_2"]["x0"])]
    base = adjusted_field(job, nominal_folder)
    coefficients = recovery_coefficients(job)
    full, control = run_tasks([("recovery against the full truth", _full_task,
                                (job, truth_folder, sst_folder, base, x0s, folder)),
                               ("recovery against the control truth", _control_task, (job, base, x0s, folder))],
                              job.workers, progress)
    return {"parameters": 12 + len(coefficients), "coefficients": len(coefficients),
            "normal_matrix_mb": (12 + len(coefficients)) ** 2 * 8 / 1e6,
            "full": full, "control": control, "rtn_before": nfig["rtn"], "seconds": time.perf_counter() - t_start,
            "noise_um_s": job.sst_noise * 1e6, "observation_step_s": job.recovery_observation_step}


def _experiment(job, f, label, title):
    out = [f"### {title}", "",
           "| iteration | pre-fit RMS [um/s] | post-fit RMS [um/s] | condition (equilibrated) | accumulate [s] | solve [s] |",
           "|---|---|---|---|---|---|"]
    for it in f["iterations"]:
        if it.get("rejected"):
            out.append(f"| {it['iteration']} | {it['prefit_rms_um_s']:.2f} | rejected: worse than the iterate "
                       f"before | - | {it['seconds_accumulate']:.0f} | - |")
            continue
        out.append(f"| {it['iteration']} | {it['prefit_rms_um_s']:.2f} | {it['postfit_rms_um_s']:.2f} | "
                   f"{it.get('condition_number', math.nan):.1e} | {it['seconds_accumulate']:.0f} | {it['seconds_solve']:.1f} |")
    state = ("diverged: the last update raised the residual, so the iterate before it is kept" if f.get("diverged")
             else "converged (post-fit RMS within twice the noise)" if f.get("converged")
             else "not converged within the iterations (post-fit RMS above twice the noise)")
    out += ["", f"Result: {state}."]
    out += ["", "| degree | signal | nominal error | recovered error | formal sigma |", "|---|---|---|---|---|"]
    rec, nom = f["degree_errors_recovered"], f["degree_errors_nominal"]
    for n in sorted(rec, key=int):
        if int(n) <= job.recovery_degree and (int(n) <= 6 or int(n) % 5 == 0) or int(n) > job.recovery_degree:
            out.append(f"| {n} | {rec[n]['signal']:.2e} | {nom[n]['error']:.2e} | {rec[n]['error']:.2e} | "
                       f"{rec[n].get('formal', math.nan):.1e} |")
    out += ["", "True minus orbit with the recovered field and states (min / max / RMS, m):", ""]
    for name, r in f["rtn_after"].items():
        out.append(f"- {name}: radial {r['radial'][0]:+.1f} / {r['radial'][1]:+.1f} / {r['radial'][2]:.1f}; "
                   f"along {r['along'][0]:+.1f} / {r['along'][1]:+.1f} / {r['along'][2]:.1f}; "
                   f"cross {r['cross'][0]:+.1f} / {r['cross'][1]:+.1f} / {r['cross'][2]:.1f}")
    out += ["", f"![degree errors](recovery/degree_errors_{label}.png)", ""]
    return out


def report_section(job, f):
    out = ["## Gravity recovery from SST (beyond the study)", "",
           f"{f['coefficients']} coefficient corrections (complete to degree {job.recovery_degree}"
           + (" plus the resonant pairs above it" if job.recovery_resonant else "") +
           f") and both epoch states from {f['full']['iterations'][-1]['observations']:,} range-rates "
           f"(8 s counts every {f['observation_step_s']:g} s, noise {f['noise_um_s']:g} um/s), starting from the "
           f"adjusted nominal field and orbits.  Normal matrix {f['parameters']}^2 = {f['normal_matrix_mb']:.0f} MB, "
           f"accumulated chunk by chunk (the sensitivities are never stored for the arc); {f['seconds']:.0f} s for "
           "both experiments in parallel.", "",
           "Before (nominal orbits, true minus nominal, m): " + "; ".join(
               f"{n} radial {r['radial']['min_m']:+.0f}/{r['radial']['max_m']:+.0f}, along {r['along']['min_m']:+.0f}/"
               f"{r['along']['max_m']:+.0f}, cross {r['cross']['min_m']:+.0f}/{r['cross']['max_m']:+.0f}"
               for n, r in f["rtn_before"].items() if n != "without_resonant"), ""]
    out += _experiment(job, f["full"], "full", "Against the full truth (degrees above the estimated set alias into it)")
    out += _experiment(job, f["control"], "control", "Against a control truth restricted to the estimated set")
    return out
