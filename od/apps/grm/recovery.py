"""The recovery stage: Stokes-coefficient corrections to the nominal field from SST range-rates (GRM §3.5).

"It is anticipated that the difference between the nominal and true measurements would be used
to recover the true geopotential field."  The observations are the truth's integrated one-way
Doppler range-rates over 8 s (the mean of two consecutive 4 s rates of the SST stage) every
``observation_step`` seconds, with white noise of ``sst.noise_um_s``.  The model is the pair of
orbits with the adjusted nominal field, in arcs of ``arc_days`` (one day by default), as gravity
missions are processed: each arc starts from both satellites' epoch states, which are estimated
per arc (a-priori: the nominal orbits' states at the arc start, sigma ``state_sigma_m``; SST alone
fixes the pair's relative motion far better than its absolute position).  Global are the
corrections to every coefficient of degrees 2..``degree`` (all orders) and to the resonant
coefficients above it.  Short arcs keep the state corrections small enough for the linearisation
to hold: over a single 32-day arc the along-track errors of hundreds of metres make Gauss-Newton
overshoot.

Weights: against the control truth (the estimated set only) the range-rates carry their noise alone.
The full truth also holds the degrees above the set, millimetres per second at this altitude, which
no estimated coefficient represents: its experiment weights the range-rates with the noise and
``recovery.omission_um_s`` in quadrature, so that the arc states' a-priori keeps them near the
nominal orbits instead of letting them move hundreds of kilometres to fit the omitted signal, and
the coefficients can carry a Kaula-rule a-priori (``recovery.kaula_factor``: sigma f 1e-5 / n^2
about the unadjusted nominal field's values, JGM3's where it has them and zero above), which bounds
the aliasing into the weakly determined ones.  The a-priori is about the unadjusted field, not
the adjusted one: the nominal fit's resonant coefficients absorb the orbit's resonant errors and sit
up to a hundred times their signal away from the truth, and a recovery must be free to undo that.

Computed observation = model geometric 8 s range-rate + the truth's light-time part (one-way
minus geometric), which the model and true pairs share to far below the noise.  Partials:
d rate / d p = [e(t) . dS(t) - e(t-8) . dS(t-8)] / 8 with e the line-of-sight unit vector and dS
the difference of the two satellites' position sensitivities, integrated with the orbits
(variational equations of the compiled integrator, 6 x (6 + p) per satellite).

Normal equations: the sensitivities are never stored.  Each arc is integrated chunk by chunk
(1024 steps); each chunk's rows (n_obs x (12 + p)) are added to the arc's blocks (N_ll 12 x 12,
N_lg 12 x p, b_l) and the global N_gg (p x p), b_g, and dropped.  The arc states are reduced onto
the coefficients (Schur complement), the reduced p x p system is solved by an equilibrated
Cholesky, its inverse gives the formal sigmas, and each arc's states are back-substituted.  For
p = 1373 and 32 arcs that is 15 MB + 32 x 133 kB.
"""
from __future__ import annotations

import math
import time

import numpy as np

from models.forces import EarthGravity, ForceModel
from models.gravity import GravityField
from models.propagation.fixed_abm import AbmIntegrator
from models.propagation.kernel import CompiledForces
from od.estimation.arcwise import ArcNormals, DampedArcwiseLeastSquares

from ..study import Task
from .job import RATE_SPAN
from .nominal import adjusted_field, load_nominal, rtn_differences, truth_coefficients
from .sst import load_sst
from .truth import load_truth

CHUNK = 1024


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


def arcs(job):
    """The recovery's arcs: (start, end) times [s] of ``recovery.arc_days`` each (the last may be shorter)."""
    L = job.recovery_arc_days * 86400.0
    edges = list(np.arange(0.0, job.duration - 1e-6, L)) + [job.duration]
    return list(zip(edges[:-1], edges[1:]))


def state_scale(p: int) -> np.ndarray:
    """The scaled units of one arc's parameters and the coefficients: m, mm/s (both satellites), 1e-9."""
    return np.concatenate([np.ones(3), np.full(3, 1e-3), np.ones(3), np.full(3, 1e-3), np.full(p, 1e-9)])


def _arc_orbits(job, field, coefficients, x0s, t0, t1, variational):
    """The two satellites' compiled integrators over one arc (with the Stokes-coefficient sensitivities
    when ``variational``)."""
    out = []
    for k, x0 in enumerate(x0s):
        model = ForceModel([EarthGravity(field, estimate=coefficients if variational else [])], job.rotation())
        params = model.components[0].parameters if variational else None
        out.append(AbmIntegrator(CompiledForces(model, t0, t1), x0, t0, job.recovery_step, job.order,
                                 job.satellites[k].reference, params=params))
    return out


def accumulate(job, field, arc_states, coefficients, obs, lt, obs_t, progress=None, truth=None,
               variational=True, sigma=None):
    """One pass over the arcs with the field ``field`` and the arcs' epoch states ``arc_states``
    (one pair of 6-vectors per arc): the :class:`Normals` (or, when not ``variational``, only the
    residuals), and with ``truth`` the true-minus-orbit RTN differences of both satellites [m].
    ``sigma`` is the range-rates' standard deviation in the weights (default: the SST noise).

    A range-rate is used in the arc that holds both ends of its 8 s span.  Each arc is integrated chunk
    by chunk (1024 steps); each chunk's rows are added to the normal equations and dropped."""
    p = len(coefficients)
    step = job.recovery_step
    lag = int(round(RATE_SPAN / step))
    obs_index = {int(round(t / step)): i for i, t in enumerate(obs_t)}
    w = 1.0 / (job.sst_noise if sigma is None else sigma) ** 2
    normals = ArcNormals(p, len(arc_states), 12)
    scale = state_scale(p)
    rtn = [[], []]
    elapsed = 0.0
    for k, ((t0, t1), x0s) in enumerate(zip(arcs(job), arc_states)):
        integs = _arc_orbits(job, field, coefficients, x0s, t0, t1, variational)
        n_steps = int(round((t1 - t0) / step))
        done = 0
        prev = None                         # the last `lag` nodes of the previous chunk: (g, rho, node)
        while done < n_steps:
            n = min(CHUNK, n_steps - done)
            ra, rb = integs[0].advance(n), integs[1].advance(n)
            if truth is not None:
                for i, run in enumerate((ra, rb)):
                    if prev is not None:                      # the arc's first node is shared with the last arc
                        rtn[i].append(rtn_differences(truth[i], run))
                    else:
                        rtn[i].append(rtn_differences(truth[i], run)[(1 if k else 0):])
            d = ra.x[:, :3] - rb.x[:, :3]
            rho = np.linalg.norm(d, axis=1)
            node = np.round(ra.t / step).astype(np.int64)
            if variational:
                e = d / rho[:, None]
                g = np.empty((rho.size, 12 + p))
                g[:, 0:6] = np.einsum("ni,nij->nj", e, ra.X[:, :3, :6])
                g[:, 6:12] = -np.einsum("ni,nij->nj", e, rb.X[:, :3, :6])
                g[:, 12:] = np.einsum("ni,nij->nj", e, ra.X[:, :3, 6:] - rb.X[:, :3, 6:])
                g *= scale
            else:
                g = np.zeros((rho.size, 0))
            if prev is not None:
                g, rho, node = np.vstack([prev[0], g]), np.concatenate([prev[1], rho]), np.concatenate([prev[2], node])
            sel = np.array([j for j in range(lag, node.size) if int(node[j]) in obs_index], np.int64)
            if sel.size:
                oi = np.array([obs_index[int(node[j])] for j in sel])
                r = obs[oi] - ((rho[sel] - rho[sel - lag]) / RATE_SPAN + lt[oi])
                if variational:
                    normals.add(k, (g[sel] - g[sel - lag]) / RATE_SPAN, r, w, oi)
                else:
                    normals.add_residuals(r, w, oi)
            prev = (g[-lag:].copy(), rho[-lag:].copy(), node[-lag:].copy())
            done += n
            if progress is not None:
                progress(elapsed + done * step)
        elapsed += t1 - t0
    rtn = [np.concatenate(r) for r in rtn] if truth is not None else None
    return normals, rtn


def coefficient_values(field: GravityField, coefficients) -> np.ndarray:
    """The field's values of ``coefficients`` (("C" or "S", n, m) each); :func:`recovered_field` writes them back."""
    return np.array([(field.C if k == "C" else field.S)[n, m] for k, n, m in coefficients])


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


def _rtn_summary(job, rtn):
    return {job.satellites[k].name: {c: [float(d[:, i].min()), float(d[:, i].max()), float(np.sqrt(np.mean(d[:, i] ** 2)))]
                                     for i, c in enumerate(("radial", "along", "cross"))} for k, d in enumerate(rtn)}


def kaula_information(coefficients, factor):
    """The a-priori information (1 / sigma^2, in the scaled unit 1e-9) of each coefficient under
    Kaula's rule, sigma = factor * 1e-5 / n^2 (zero information when ``factor`` is 0)."""
    if factor <= 0.0:
        return np.zeros(len(coefficients))
    return np.array([(n ** 2 / (factor * 1e-5 / 1e-9)) ** 2 for _, n, _ in coefficients])


UNIT = np.concatenate([np.ones(3), np.full(3, 1e-3)])      #: the arc states' scaled units (m, mm/s)


class SSTRecoveryProblem:
    """The recovery as the problem of :class:`od.estimation.arcwise.DampedArcwiseLeastSquares`: the
    globals are the coefficients (unit 1e-9), the locals both satellites' epoch states per arc (m,
    mm/s); the observations the truth's 8 s range-rates with their noise, the model the pair of
    orbits with the coefficients' field."""
    kind = "sst_range_rate"

    def __init__(self, job, truth, sst, base, apriori, omission=0.0, progress=None):
        self.job, self.truth, self.base, self.progress = job, truth, base, progress
        self.coefficients = recovery_coefficients(job)
        self.names = [f"{k}{n},{m}" for k, n, m in self.coefficients]
        step = job.recovery_observation_step
        obs_t = np.arange(step, job.duration + 1e-6, step)
        self.t = obs_t[obs_t >= RATE_SPAN + job.step]
        self.obs, self.lt = _observations(job, truth, sst, self.t)
        self.spans = arcs(job)
        self.n_arcs, self.local_size = len(self.spans), 12
        self.x_ap = np.array([[apriori[0].state(np.array([t0]))[0], apriori[1].state(np.array([t0]))[0]]
                              for t0, _ in self.spans])
        self.noise = job.sst_noise
        self.sigma = math.hypot(job.sst_noise, omission)
        self.start_values = coefficient_values(base, self.coefficients)

    def _values(self, g):
        return g * 1e-9

    def states(self, loc):
        return np.asarray(loc).reshape(self.n_arcs, 2, 6) * UNIT

    def start(self):
        return self.start_values / 1e-9, (self.x_ap / UNIT).reshape(self.n_arcs, 12)

    def apriori(self):
        """(state mean, state information, coefficient mean, coefficient information), scaled: the
        states about the a-priori orbits (sigma ``state_sigma_m`` and a thousandth of it in m/s), the
        coefficients about the unadjusted nominal field (the Kaula rule; none when its factor is 0)."""
        job = self.job
        return ((self.x_ap / UNIT).reshape(self.n_arcs, 12), np.full(12, 1.0 / job.recovery_state_sigma ** 2),
                coefficient_values(job.nominal_field(True), self.coefficients) / 1e-9,
                kaula_information(self.coefficients, job.recovery_kaula))

    def normals(self, g, loc):
        field = recovered_field(self.base, self.coefficients, self._values(g))
        normals, _ = accumulate(self.job, field, self.states(loc), self.coefficients, self.obs, self.lt, self.t,
                                self.progress, sigma=self.sigma)
        return normals

    def evaluate(self, g, loc):
        field = recovered_field(self.base, self.coefficients, self._values(g))
        res, rtn = accumulate(self.job, field, self.states(loc), self.coefficients, self.obs, self.lt, self.t,
                              truth=self.truth, variational=False, sigma=self.sigma)
        res.extra["rtn"] = rtn
        return res


def _log_entry(e, job, n_arcs):
    """An iteration of the estimator as the stage records it (um/s, the largest state correction in m)."""
    dl = e["largest_local_correction"].reshape(n_arcs, 2, 6)
    out = {"iteration": e["iteration"], "observations": e["observations"], "prefit_rms_um_s": e["prefit_rms"] * 1e6,
           "predicted_rms_um_s": e["predicted_rms"] * 1e6, "seconds_accumulate": e["seconds_accumulate"],
           "seconds_solve": e["seconds_solve"], "condition_number": e["condition_number"],
           "largest_state_correction_m": float(np.linalg.norm(dl[:, :, :3], axis=2).max())}
    if "step_fraction" in e:
        out["step_fraction"] = e["step_fraction"]
    out.update(line_search=[[f, r * 1e6] for f, r in e["line_search"]], achieved_rms_um_s=e["achieved_rms"] * 1e6,
               seconds_line_search=e["seconds_line_search"])
    return out


def recover(job, truth, sst, base, apriori, folder, label, progress=None, omission=0.0) -> dict:
    """One recovery experiment: observations from ``truth``/``sst``; model from the field ``base`` and
    the a-priori orbits ``apriori`` (two trajectories: each arc starts from their states at its start),
    solved by the damped arc-wise Gauss-Newton of :mod:`od.estimation.arcwise` over
    ``recovery.iterations`` passes.

    ``omission`` [m/s] is the signal of the truth that the estimated coefficients cannot represent
    (its degrees above the set).  It is added in quadrature to the noise in the weights: against
    1 um/s weights the omitted millimetres per second would be fitted by moving the arc states
    hundreds of kilometres, far beyond their a-priori, where the linearisation no longer holds.
    Converged means the achieved RMS within twice the noise, or, where the omission sets the floor,
    a full Gauss-Newton step that lowers the RMS by less than 1 %."""
    t_start = time.perf_counter()
    pb = SSTRecoveryProblem(job, truth, sst, base, apriori, omission, progress)
    sol = DampedArcwiseLeastSquares(pb, max(job.recovery_iterations, 1)).solve()
    coefficients, p = pb.coefficients, len(pb.coefficients)
    tv = truth_values(job, coefficients)
    values = sol.values * 1e-9
    fitted = bool(sol.iterations) and any("step_fraction" in e for e in sol.iterations)
    sigma = np.sqrt(np.clip(np.diag(sol.covariance), 0, None)) * 1e-9 if fitted else None
    deg_rec = degree_errors(coefficients, values, tv, sigma)
    deg_nom = degree_errors(coefficients, pb.start_values, tv)
    np.savez(folder / f"recovered_{label}.npz", coefficients=np.array(pb.names), start=pb.start_values,
             estimate=values, sigma=sigma if sigma is not None else np.full(p, np.nan), truth=tv,
             arc_states=pb.states(sol.local_values), arc_apriori=pb.x_ap)
    from .figures import degree_plot
    degree_plot(job, deg_rec, deg_nom, folder / f"degree_errors_{label}.png", label)
    return {"iterations": [_log_entry(e, job, pb.n_arcs) for e in sol.iterations], "converged": sol.converged,
            "convergence": sol.termination or None, "stalled": sol.history[0]["stalled"],
            "start_rms_um_s": float(np.sqrt(np.mean(sol.prefit ** 2))) * 1e6 if sol.prefit is not None else math.nan,
            "achieved_rms_um_s": float(np.sqrt(np.mean(sol.postfit ** 2))) * 1e6, "data_sigma_um_s": pb.sigma * 1e6,
            "arcs": pb.n_arcs, "parameters": 12 * pb.n_arcs + p,
            "degree_errors_recovered": {str(k): v for k, v in deg_rec.items()},
            "degree_errors_nominal": {str(k): v for k, v in deg_nom.items()},
            "rtn_after": _rtn_summary(job, sol.history[0]["rtn"]), "seconds": time.perf_counter() - t_start}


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


def _days(progress):
    return (lambda t: progress(t / 86400.0)) if progress is not None else None


def _full_task(job, truth_folder, sst_folder, nominal_folder, base, folder, progress=None):
    return recover(job, load_truth(job, truth_folder), load_sst(sst_folder), base, load_nominal(job, nominal_folder),
                   folder, "full", _days(progress), omission=job.recovery_omission)


def _control_task(job, nominal_folder, base, folder, progress=None):
    from .sst import sst_series
    field_ = control_field(job)
    trajs = [job.orbit(k, field_)[0] for k in range(len(job.satellites))]
    return recover(job, trajs, sst_series(job, trajs), base, load_nominal(job, nominal_folder), folder, "control",
                   _days(progress))


def recovery_stage(job, ctx) -> dict:
    """The recovery against the full truth (its degrees above the estimated set alias into it) and
    against a control truth restricted to the estimated set (the estimator alone), side by side."""
    truth_folder, nominal_folder, sst_folder, folder = (ctx.input("truth"), ctx.input("nominal"), ctx.input("sst"),
                                                        ctx.path)
    t_start = time.perf_counter()
    nres = ctx.results("nominal")
    base = adjusted_field(job, nominal_folder)
    p = len(recovery_coefficients(job))
    n_arcs = len(arcs(job))
    days = job.duration / 86400.0
    full, control = ctx.runner.run(
        [Task("recovery against the full truth", _full_task,
              (job, truth_folder, sst_folder, nominal_folder, base, folder), size=days),
         Task("recovery against the control truth", _control_task, (job, nominal_folder, base, folder), size=days)],
        ctx.progress, unit="day", desc="grm recovery")
    return {"parameters": 12 * n_arcs + p, "coefficients": p, "arcs": n_arcs, "arc_days": job.recovery_arc_days,
            "normal_matrix_mb": (p * p + n_arcs * 12 * (12 + p)) * 8 / 1e6,
            "full": full, "control": control, "rtn_before": nres["rtn"], "seconds": time.perf_counter() - t_start,
            "noise_um_s": job.sst_noise * 1e6, "observation_step_s": job.recovery_observation_step}


def _experiment(job, f, label, title):
    out = [f"### {title}", "",
           f"Residual RMS with the starting field and states: {f['start_rms_um_s']:.2f} um/s; range-rates weighted "
           f"with sigma {f.get('data_sigma_um_s', math.nan):.0f} um/s.", "",
           "| iteration | pre-fit RMS [um/s] | predicted [um/s] | step kept | achieved [um/s] | largest state "
           "correction [m] | condition (equilibrated) | accumulate [s] | line search [s] |",
           "|---|---|---|---|---|---|---|---|---|"]
    for it in f["iterations"]:
        kept = f"{it['step_fraction']:g}" if "step_fraction" in it else "none lowers the residual"
        out.append(f"| {it['iteration']} | {it['prefit_rms_um_s']:.2f} | {it['predicted_rms_um_s']:.2f} | {kept} | "
                   f"{it['achieved_rms_um_s']:.2f} | {it['largest_state_correction_m']:.1f} | "
                   f"{it['condition_number']:.1e} | {it['seconds_accumulate']:.0f} | {it['seconds_line_search']:.0f} |")
    state = ("converged (achieved RMS within twice the noise)" if f.get("convergence") == "noise"
             else "converged (a full step lowered the RMS by less than 1 %: the omitted signal sets the floor)"
             if f.get("convergence") == "floor"
             else "stalled: no fraction of the last update lowers the residual, so the model cannot fit the "
                  "data further from there" if f.get("stalled")
             else "not converged within the iterations (achieved RMS above twice the noise)")
    out += ["", f"Result: {state}; achieved residual RMS {f['achieved_rms_um_s']:.2f} um/s."]
    rec, nom = f["degree_errors_recovered"], f["degree_errors_nominal"]
    degs = sorted(rec, key=int)
    better = [n for n in degs if rec[n]["error"] < nom[n]["error"]]
    ratio = np.median([rec[n]["error"] / nom[n]["error"] for n in degs])
    formal = [rec[n]["error"] / rec[n]["formal"] for n in degs if rec[n].get("formal", 0) > 0]
    out += ["", f"The recovered field is closer to the truth than the nominal at {len(better)} of {len(degs)} degrees "
            f"(median ratio of the errors, recovered / nominal: {ratio:.2g})"
            + (f"; the recovered errors are a median {np.median(formal):.2g} times their formal sigmas" if formal else "")
            + "."]
    out += ["", "| degree | signal | nominal error | recovered error | formal sigma |", "|---|---|---|---|---|"]
    for n in sorted(rec, key=int):
        if int(n) <= job.recovery_degree and (int(n) <= 6 or int(n) % 5 == 0) or int(n) > job.recovery_degree:
            out.append(f"| {n} | {rec[n]['signal']:.2e} | {nom[n]['error']:.2e} | {rec[n]['error']:.2e} | "
                       f"{rec[n].get('formal', math.nan):.1e} |")
    out += ["", "True minus the arc orbits with the recovered field and arc states (min / max / RMS, m):", ""]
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
           f"), and both satellites' epoch states in each of {f['arcs']} arcs of {f['arc_days']:g} d, from "
           f"{f['full']['iterations'][-1]['observations']:,} range-rates (8 s counts every {f['observation_step_s']:g} s, "
           f"noise {f['noise_um_s']:g} um/s), starting from the adjusted nominal field and the nominal orbits' states "
           f"at each arc start (a-priori sigma {job.recovery_state_sigma:g} m)"
           + (f"; each coefficient has a Kaula a-priori sigma {job.recovery_kaula:g} x 1e-5 / n^2 about the "
                "unadjusted nominal field"
              if job.recovery_kaula > 0 else "") +
           f".  {f['parameters']} parameters: the arc "
           f"states are reduced onto the coefficients arc by arc, so the normal equations hold "
           f"{f['normal_matrix_mb']:.0f} MB ({f['coefficients']}^2 plus a 12 x {12 + f['coefficients']} block per arc), "
           f"accumulated chunk by chunk (the sensitivities are never stored); {f['seconds']:.0f} s for both "
           "experiments in parallel.", "",
           "Before (nominal orbits, true minus nominal, m): " + "; ".join(
               f"{n} radial {r['radial']['min_m']:+.0f}/{r['radial']['max_m']:+.0f}, along {r['along']['min_m']:+.0f}/"
               f"{r['along']['max_m']:+.0f}, cross {r['cross']['min_m']:+.0f}/{r['cross']['max_m']:+.0f}"
               for n, r in f["rtn_before"].items() if n != "without_resonant"), ""]
    out += _experiment(job, f["full"], "full", "Against the full truth (degrees above the estimated set alias into it)")
    out += _experiment(job, f["control"], "control", "Against a control truth restricted to the estimated set")
    return out
