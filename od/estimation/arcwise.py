"""Arc-wise least squares: global parameters (gravity coefficients) and per-arc local ones (the arcs'
epoch states), the locals reduced onto the globals, solved by damped Gauss-Newton.

This is how gravity missions are processed: the data come in arcs (a day each), each arc has its
own epoch states, and the global parameters are common to all.  The normal equations are kept
arc-wise (:class:`ArcNormals`: per arc the local block N_ll, the coupling N_lg and b_l; the global
N_gg and b_g), the local parameters are reduced onto the global ones (the Schur complement
N_r = N_gg - sum_k N_gl N_ll^-1 N_lg), the reduced system is solved by the toolkit's equilibrated
Cholesky (:func:`od.estimation.normal.solve_normal`), and each arc's corrections are
back-substituted.

:class:`DampedArcwiseLeastSquares` iterates: each pass forms the normal equations, and the update is
tried at the fractions :data:`STEP_FRACTIONS` by passes without the variational equations; the
first that lowers the cost (the data's chi-square plus the a-priori terms) is kept.  When none does,
the model cannot fit the data any better from there and the iteration stops (stalled).  It
converges when the residual RMS is within twice the noise ("noise"), or, where a signal the model
cannot represent sets the floor, when a full step lowers the RMS by less than 1 % ("floor").

The problem (the measurements and their model) is the caller's; it provides, in the scaled units
of its parameters: ``names``, ``n_arcs``, ``local_size``, ``noise``, ``sigma`` (the weights' sigma),
``start() -> (globals, locals)``, ``apriori() -> (local mean, local information, global mean,
global information)``, ``normals(globals, locals) -> ArcNormals`` (with the partials) and
``evaluate(globals, locals) -> ArcNormals`` (the residuals only), and the observation times ``t``.

>>> import numpy as np
>>> n = ArcNormals(p=1, n_arcs=2, local_size=1)
>>> n.add(0, np.array([[1.0, 1.0]]), np.array([2.0]), 1.0); n.add(1, np.array([[1.0, -1.0]]), np.array([0.0]), 1.0)
>>> dl, dg, cov, cond, chi2 = solve_arcwise(n, np.array([1.0]), np.zeros((2, 1)))
>>> np.round(dg, 6).tolist()     # min (l0+g-2)^2 + (l1-g)^2 + l0^2 + l1^2 at g = 1
[1.0]
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg

from .normal import solve_normal
from .solution import MAX_WEIGHTED_RMS, Solution, residual_verdict

__all__ = ["ArcNormals", "solve_arcwise", "DampedArcwiseLeastSquares", "STEP_FRACTIONS"]

#: the damped Gauss-Newton's line search
STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.125, 0.0625)


class ArcNormals:
    """The normal equations of one pass, arc-wise (see the module docstring), in scaled units; also
    r^T W r, the number of observations, the residuals and the observations they belong to."""

    def __init__(self, p: int, n_arcs: int, local_size: int):
        self.p, self.L = p, local_size
        self.Nll = np.zeros((n_arcs, local_size, local_size))
        self.Nlg = np.zeros((n_arcs, local_size, p))
        self.bl = np.zeros((n_arcs, local_size))
        self.Ngg = np.zeros((p, p))
        self.bg = np.zeros(p)
        self.rr = 0.0
        self.nobs = 0
        self.residuals = []
        self.rows = []
        self.extra = {}

    def add(self, k, A, r, w, rows=None):
        """Rows A (n x (L + p), scaled) with residuals r of weight w, observed in arc k."""
        N = w * (A.T @ A)
        b = w * (A.T @ r)
        L = self.L
        self.Nll[k] += N[:L, :L]
        self.Nlg[k] += N[:L, L:]
        self.bl[k] += b[:L]
        self.Ngg += N[L:, L:]
        self.bg += b[L:]
        self.add_residuals(r, w, rows)

    def add_residuals(self, r, w, rows=None):
        """Residuals r of weight w (a pass without the partials)."""
        self.rr += w * float(r @ r)
        self.nobs += r.size
        self.residuals.append(r)
        if rows is not None:
            self.rows.append(np.asarray(rows))

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(np.concatenate(self.residuals) ** 2)))


def solve_arcwise(normals: ArcNormals, prior, offsets, prior_g=None, offset_g=None, names=None):
    """Solve the arc-wise normal equations: (local corrections (n_arcs, L), global corrections (p,),
    their covariance, the condition number of the reduced system, the predicted post-fit r^T W r).

    ``prior`` (L,) is the locals' a-priori information and ``offsets`` (n_arcs, L) the a-priori minus
    the current values (scaled units), so the constraint holds on the total correction across
    iterations; ``prior_g`` and ``offset_g`` (p,) are the same for the globals (none by default)."""
    Nr = normals.Ngg.copy()
    br = normals.bg.copy()
    facs = []
    for k in range(normals.Nll.shape[0]):
        Nl = normals.Nll[k] + np.diag(prior)
        bl = normals.bl[k] + prior * offsets[k]
        cf = scipy.linalg.cho_factor(Nl, lower=True)
        X = scipy.linalg.cho_solve(cf, np.column_stack([normals.Nlg[k], bl]))
        Nr -= normals.Nlg[k].T @ X[:, :-1]
        br -= normals.Nlg[k].T @ X[:, -1]
        facs.append((cf, bl))
    Nr = 0.5 * (Nr + Nr.T)
    if prior_g is None:
        prior_g, offset_g = np.zeros(normals.p), np.zeros(normals.p)
    dg, cov, cond = solve_normal(Nr + np.diag(prior_g), br + prior_g * offset_g, names, covariance=True,
                                 exact_condition=True)
    dl = np.array([scipy.linalg.cho_solve(cf, bl - normals.Nlg[k] @ dg) for k, (cf, bl) in enumerate(facs)])
    chi2 = normals.rr - 2 * float(normals.bg @ dg) + float(dg @ normals.Ngg @ dg)
    for k in range(dl.shape[0]):
        chi2 += -2 * float(normals.bl[k] @ dl[k]) + float(dl[k] @ normals.Nll[k] @ dl[k]) \
            + 2 * float(dl[k] @ normals.Nlg[k] @ dg)
    return dl, dg, cov, cond, chi2


class DampedArcwiseLeastSquares:
    """``DampedArcwiseLeastSquares(problem, iterations=1).solve()`` -> Solution (see the module
    docstring): ``values`` the global parameters, ``local_values`` (n_arcs, L) the arcs' ones, the
    residual rows the problem's observations, ``termination`` "noise" or "floor" when converged."""

    def __init__(self, problem, iterations: int = 1, fractions=STEP_FRACTIONS, floor_gain: float = 0.01):
        if iterations < 1:
            raise ValueError(f"iterations must be at least 1, got {iterations}")
        self.problem = problem
        self.iterations = iterations
        self.fractions = tuple(fractions)
        self.floor_gain = floor_gain

    def _cost(self, res, g, loc):
        l_mean, l_info, g_mean, g_info = self.problem.apriori()
        n = self.problem.n_arcs
        return (res.rr + float(np.sum(l_info * ((l_mean - loc).reshape(n, -1)) ** 2))
                + float(np.sum(g_info * (g_mean - g) ** 2)))

    def _line_search(self, g, loc, dl, dg, current, current_cost):
        """The first fraction of the update that lowers the cost: (fraction, g, loc, residuals, cost,
        tried) or None for the fraction when none does."""
        tried = []
        for frac in self.fractions:
            g_try, l_try = g + frac * dg, loc + frac * dl
            res = self.problem.evaluate(g_try, l_try)
            c_try = self._cost(res, g_try, l_try)
            tried.append([frac, res.rms])
            if c_try < current_cost:
                return frac, g_try, l_try, res, c_try, tried
        return None, g, loc, None, current_cost, tried

    def solve(self) -> Solution:
        pb = self.problem
        t_start = time.perf_counter()
        g, loc = pb.start()
        g0 = g.copy()
        l_mean, l_info, g_mean, g_info = pb.apriori()
        res = first = pb.evaluate(g, loc)
        current, current_cost = first.rms, self._cost(first, g, loc)
        log, cov, settled, stalled = [], None, False, False
        for it in range(self.iterations):
            t0 = time.perf_counter()
            normals = pb.normals(g, loc)
            t1 = time.perf_counter()
            offsets = (l_mean - loc).reshape(pb.n_arcs, -1)
            dl, dg, cov_try, cond, chi2 = solve_arcwise(normals, l_info, offsets, g_info, g_mean - g, pb.names)
            entry = {"iteration": it + 1, "observations": normals.nobs, "prefit_rms": normals.rms,
                     "predicted_rms": math.sqrt(max(chi2, 0.0) / normals.nobs) * pb.sigma,
                     "seconds_accumulate": t1 - t0, "seconds_solve": time.perf_counter() - t1,
                     "condition_number": cond, "largest_local_correction": dl.reshape(pb.n_arcs, -1)}
            t2 = time.perf_counter()
            frac, g_new, l_new, res_new, cost_new, tried = self._line_search(g, loc, dl.reshape(loc.shape), dg,
                                                                             current, current_cost)
            if frac is not None:
                settled = frac == 1.0 and current - res_new.rms < self.floor_gain * current
                g, loc, res, current, current_cost, cov = g_new, l_new, res_new, res_new.rms, cost_new, cov_try
                entry["step_fraction"] = frac
            entry.update(line_search=tried, achieved_rms=current, seconds_line_search=time.perf_counter() - t2)
            log.append(entry)
            if frac is None:
                stalled = True
                break
            if current <= 1.05 * pb.noise or settled:
                break
        convergence = "noise" if current <= 2.0 * pb.noise else "floor" if settled else ""
        verdict = residual_verdict(current / pb.sigma, MAX_WEIGHTED_RMS, "the RMS settled") if convergence else ""
        if verdict:                  # a floor far above the weights' sigma: the model does not fit these data
            convergence = ""
        return self._solution(verdict, g, g0, loc, cov, res, first, log, convergence, stalled, time.perf_counter() - t_start)

    def _solution(self, verdict, g, g0, loc, cov, res, first, log, convergence, stalled, seconds):
        pb = self.problem
        rows = np.concatenate(res.rows) if res.rows else np.arange(res.nobs)
        post = np.concatenate(res.residuals)
        pre = np.concatenate(first.residuals)
        message = "" if convergence else verdict or (
            "stalled: no fraction of the last update lowers the cost, so the model cannot fit the data further "
            "from there" if stalled else "not converged within the iterations (the residual RMS is above twice "
                                          "the noise)")
        n = len(pb.names)
        return Solution(estimator="arc-wise damped Gauss-Newton", epoch=0.0, names=list(pb.names), values=g.copy(),
                        apriori=g0, covariance=cov if cov is not None else np.full((n, n), np.nan),
                        t=np.asarray(pb.t)[rows], kinds=np.full(rows.size, pb.kind, object), postfit=post,
                        prefit=pre if pre.size == post.size else None, row_sigma=np.full(rows.size, pb.sigma),
                        edited=np.zeros(rows.size, bool), converged=bool(convergence), message=message,
                        iterations=log, termination=convergence, local_values=loc.copy(),
                        history=[{"seconds": seconds, "stalled": stalled, **res.extra}],
                        state_representation="arc-wise")
