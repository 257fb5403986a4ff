"""Robust factor-graph smoother on gtsam: the batch problem as a factor graph.

Variables: ``x0`` -- the epoch state and the force model's estimated parameters in
one vector --, one clock per GPS epoch, one float ambiguity per phase arc.
Factors: one per observation, error = computed - observed, with a robust noise
model (Huber or Cauchy M-estimator around the measurement sigma), so gross errors
are down-weighted by the optimiser itself instead of by hand-tuned editing; prior
factors for the a-priori state, parameters and ambiguities.  Solved with gtsam's
Levenberg-Marquardt.  The orbit part of each factor's Jacobian comes from the
same variational equations and measurement partials as the batch estimator; the
predictions for a given ``x0`` are computed once for all factors and cached.
"""
from __future__ import annotations

import time

import gtsam
import numpy as np

from .problem import Problem
from .solution import Solution

__all__ = ["RobustSmoother"]


class RobustSmoother:
    """``RobustSmoother(problem, robust="huber").solve()`` -> Solution: Levenberg-Marquardt over the
    whole graph, or with ``incremental={...}`` (the options of :meth:`solve_incremental`, ``{}`` for
    the defaults) gtsam's iSAM2 as the data arrive; ``robust``: "huber", "cauchy" or "none"."""

    def __init__(self, problem: Problem, robust="huber", k=None, max_iterations=50, incremental: dict | None = None):
        if problem.state != "cartesian":
            raise ValueError("the factor graph needs a Cartesian epoch state")
        self.problem = problem
        self.model = problem.model
        self.robust = robust.lower()
        self.k = k if k is not None else (1.345 if self.robust == "huber" else 2.3849)
        self.max_iter = max_iterations
        self.n_orbit = 6 + len(problem.force_parameters)
        self._cache_key = None
        self.propagations = 0
        self.incremental = incremental

    def _noise(self, sigma):
        base = gtsam.noiseModel.Isotropic.Sigma(1, float(sigma))
        if self.robust == "none":
            return base
        est = (gtsam.noiseModel.mEstimator.Huber.Create(self.k) if self.robust == "huber"
               else gtsam.noiseModel.mEstimator.Cauchy.Create(self.k))
        return gtsam.noiseModel.Robust.Create(est, base)

    def _set_orbit(self, X):
        """Epoch state and force parameters of the problem from the x0 variable."""
        pb = self.problem
        x = pb.values()
        x[:self.n_orbit] = X
        pb.set_values(x)

    def _evaluate(self, X):
        """Geometric predictions (no clock, no ambiguity) and orbit partials for all rows at x0 = X."""
        key = X.tobytes()
        if key != self._cache_key:
            self._set_orbit(X)
            traj = self.problem.propagate(variational=True)
            self.propagations += 1
            comp, A = self.problem.predict(traj, np.arange(len(self.problem.measurements)), with_parameters=False)
            self._comp, self._A, self._traj = comp, A[:, :self.n_orbit], traj
            self._cache_key = key
        return self._comp, self._A

    def _factor(self, i, XK, clk_key, amb_key):
        """The robust factor of measurement row i: computed (orbit + clock [+ ambiguity]) - observed."""
        m = self.problem.measurements
        keys = [XK, clk_key[int(self.problem.clock.group[i])]]
        with_amb = m.kind[i] == "gps_phase"
        if with_amb:
            keys.append(amb_key[int(m.arc[i])])
        z = float(m.value[i])
        solver = self

        def err(this, vals, H):
            X = vals.atVector(keys[0])
            c, A = solver._evaluate(X)
            e = c[i] + vals.atVector(keys[1])[0] + (vals.atVector(keys[2])[0] if with_amb else 0.0) - z
            if H is not None:
                H[0] = A[i:i + 1]
                H[1] = np.ones((1, 1))
                if with_amb:
                    H[2] = np.ones((1, 1))
            return np.array([e])
        return gtsam.CustomFactor(self._noise(m.sigma[i]), gtsam.KeyVector(keys), err)

    def _x0_prior(self, XK, X0):
        pb = self.problem
        sig = np.where(np.isfinite(pb.sigma0[:self.n_orbit]), pb.sigma0[:self.n_orbit],
                       1e6 * np.maximum(np.abs(X0), 1.0))
        return gtsam.PriorFactorVector(XK, pb.apriori[:self.n_orbit], gtsam.noiseModel.Diagonal.Sigmas(sig))

    def _residuals(self, comp, clk, amb):
        """z - (geometry + clock [+ ambiguity]) per row."""
        pb, m = self.problem, self.problem.measurements
        post = np.empty(len(m))
        for i in range(len(m)):
            e = comp[i] + clk(int(pb.clock.group[i]))
            if m.kind[i] == "gps_phase":
                e += amb(int(m.arc[i]))
            post[i] = m.value[i] - e
        return post

    def _solution(self, X, clk, amb, cov, iterations, converged, message, t0, log_extra=None, prefit=None,
                  history=None):
        """Post-fit residuals, M-estimator weights and the Solution for x0 = X with clocks/ambiguities."""
        pb, m = self.problem, self.problem.measurements
        comp, _ = self._evaluate(X)
        post = self._residuals(comp, clk, amb)
        z = np.abs(post) / m.sigma
        w = np.where(z <= self.k, 1.0, self.k / np.maximum(z, 1e-300)) if self.robust == "huber" else \
            1.0 / (1.0 + (z / self.k) ** 2)
        if self.robust == "none":
            w = np.ones(len(m))
        self._set_orbit(X)
        traj = pb.propagate(variational=False)
        log = {"iterations": iterations, "propagations": self.propagations, "wall_s": time.perf_counter() - t0}
        log.update(log_extra or {})
        return Solution(estimator=f"factor graph ({self.robust}{', iSAM2' if history is not None else ''})", epoch=0.0,
                        names=list(pb.names[:self.n_orbit]), values=X.copy(), apriori=pb.apriori[:self.n_orbit].copy(),
                        covariance=cov, t=m.t.copy(), kinds=m.kind.copy(), other=m.other.copy(), measurements=m,
                        prefit=prefit, postfit=post, row_sigma=m.sigma.copy(), edited=np.zeros(len(m), bool),
                        iterations=[log], converged=converged, message=message, trajectory=traj,
                        eliminated_parameters=pb.clock.count + len(pb.ambiguity.parameters), weights=w,
                        history=history, parameters=list(pb.parameters)[:self.n_orbit])

    def solve(self) -> Solution:
        if self.incremental is not None:
            return self.solve_incremental(**self.incremental)
        return self._solve_batch()

    def _solve_batch(self) -> Solution:
        pb = self.problem
        m = pb.measurements
        t0 = time.perf_counter()
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        XK = gtsam.symbol("x", 0)
        X0 = pb.values()[:self.n_orbit].copy()
        values.insert(XK, X0)
        graph.add(self._x0_prior(XK, X0))
        # initial ambiguities (phase - code) and clocks (median code - geometry per epoch)
        pb.initialise_ambiguities()
        comp, _ = self._evaluate(X0)
        amb_key, amb0 = {}, {}
        for a, p in pb.ambiguity.by_arc.items():
            amb_key[a], amb0[a] = gtsam.symbol("a", a), p.value
            values.insert(amb_key[a], np.array([p.value]))
            graph.add(gtsam.PriorFactorVector(amb_key[a], np.array([p.value]),
                                              gtsam.noiseModel.Isotropic.Sigma(1, pb.ambiguity_sigma)))
        clk_key, clk0 = {}, {}
        code = m.kind == "gps_code"
        for g in range(pb.clock.count):
            rows = np.nonzero((pb.clock.group == g) & code)[0]
            clk0[g] = float(np.median(m.value[rows] - comp[rows])) if rows.size else 0.0
            clk_key[g] = gtsam.symbol("c", g)
            values.insert(clk_key[g], np.array([clk0[g]]))
        prefit = self._residuals(comp, clk0.__getitem__, amb0.__getitem__)
        for i in range(len(m)):
            graph.add(self._factor(i, XK, clk_key, amb_key))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.max_iter)
        params.setRelativeErrorTol(1e-7)
        opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        result = opt.optimize()
        X = result.atVector(XK)
        try:
            cov = gtsam.Marginals(graph, result).marginalCovariance(XK)
        except RuntimeError:
            cov = np.full((self.n_orbit, self.n_orbit), np.nan)
        converged = opt.iterations() < self.max_iter
        return self._solution(X, lambda g: result.atVector(clk_key[g])[0], lambda a: result.atVector(amb_key[a])[0],
                              cov, opt.iterations(), converged,
                              "" if converged else f"Levenberg-Marquardt stopped after {self.max_iter} iterations", t0,
                              {"error": graph.error(result)}, prefit=prefit)

    def _block(self, rows, XK, X, clk_key, amb_key, first):
        """The factors and new variables of one block of rows: the x0 prior (first block), the clocks of
        its epochs (median code minus geometry) and the ambiguities of arcs starting in it (the block's
        median phase minus code: nothing later is looked at)."""
        pb, m = self.problem, self.problem.measurements
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        if first:
            values.insert(XK, X)
            graph.add(self._x0_prior(XK, X))
        comp, _ = self._evaluate(X)
        for g in np.unique(pb.clock.group[rows]):
            g = int(g)
            if g not in clk_key:
                sel = rows[(pb.clock.group[rows] == g) & (m.kind[rows] == "gps_code")]
                clk_key[g] = gtsam.symbol("c", g)
                values.insert(clk_key[g], np.array([float(np.median(m.value[sel] - comp[sel])) if sel.size else 0.0]))
        start_values = None
        for a in np.unique(m.arc[rows[m.kind[rows] == "gps_phase"]]):
            a = int(a)
            if a not in amb_key:
                if start_values is None:
                    start_values = pb.phase_minus_code(rows)
                v0 = start_values.get(a, 0.0)
                amb_key[a] = gtsam.symbol("a", a)
                values.insert(amb_key[a], np.array([v0]))
                graph.add(gtsam.PriorFactorVector(amb_key[a], np.array([v0]),
                                                  gtsam.noiseModel.Isotropic.Sigma(1, pb.ambiguity_sigma)))
        for i in rows:
            graph.add(self._factor(int(i), XK, clk_key, amb_key))
        return graph, values

    def solve_incremental(self, chunk=600.0, relinearize_threshold=1e-3, max_steps=2, final_steps=10, tolerance=1e-3,
                          progress=None) -> Solution:
        """The same robust problem processed as the data arrive, with gtsam's iSAM2.

        Measurements are added in ``chunk``-second blocks in time order: each block brings its factors,
        the clocks of its epochs and the ambiguities of arcs that start in it (initial value: the
        block's median phase-minus-code; nothing later is looked at).  After each block iSAM2 updates
        the Bayes tree -- only the cliques the new factors touch, and x0 relinearised only when it
        moved by more than ``relinearize_threshold`` -- and repeats the update (at most ``max_steps``
        per block, ``final_steps`` after the last) until x0 changes by less than ``tolerance`` (m for
        position, mm/s for velocity, parameters as they are).  This is
        where iSAM2 helps: a near-real-time estimate after every block, at the cost of the new
        block rather than of a re-solve of everything so far.  ``Solution.history`` holds, per
        block, its end time, the x0 estimate, the wall time and the propagations so far.
        """
        pb = self.problem
        m = pb.measurements
        t0 = time.perf_counter()
        XK = gtsam.symbol("x", 0)
        X = pb.values()[:self.n_orbit].copy()
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(relinearize_threshold)
        params.relinearizeSkip = 1
        isam = gtsam.ISAM2(params)
        scale = np.ones(self.n_orbit)
        scale[3:6] = 1e3
        order = np.argsort(m.t, kind="stable")
        edges = np.arange(float(m.t[order[0]]) + chunk, float(m.t[order[-1]]) + chunk, chunk)
        clk_key, amb_key, history = {}, {}, []
        start = 0
        steps_total = 0

        def until_still(X_prev, limit):
            """iSAM2 updates (at most ``limit``) until x0 moves by less than ``tolerance`` from X_prev;
            returns (x0, updates made, still moving)."""
            n = 0
            X_now = isam.calculateEstimate().atVector(XK)
            moving = np.abs((X_now - X_prev) * scale).max() > tolerance
            while moving and n < limit:
                isam.update()
                n += 1
                X_prev, X_now = X_now, isam.calculateEstimate().atVector(XK)
                moving = np.abs((X_now - X_prev) * scale).max() > tolerance
            return X_now, n, moving

        for edge in edges:
            stop = int(np.searchsorted(m.t[order], edge, side="right"))
            rows = order[start:stop]
            start = stop
            if rows.size == 0:
                continue
            graph, values = self._block(rows, XK, X, clk_key, amb_key, first=not history)
            isam.update(graph, values)
            X, extra, _moving = until_still(X, max_steps - 1)
            steps = 1 + extra
            steps_total += steps
            history.append({"t": float(edge), "x0": X.copy(), "steps": steps, "wall_s": time.perf_counter() - t0,
                            "propagations": self.propagations})
            if progress:
                progress(f"iSAM2: data to {edge / 60:.0f} min, {steps} update(s), {self.propagations} propagations")
        # settle: after the last block, update until x0 stops moving (the final, smoothed estimate)
        isam.update()
        _X, settle, moving = until_still(X, final_steps - 1)
        settle += 1
        steps_total += settle
        result = isam.calculateEstimate()
        X = result.atVector(XK)
        if not np.all(np.isfinite(X)):
            raise RuntimeError("iSAM2: the incremental estimate is not finite (diverged)")
        try:
            cov = isam.marginalCovariance(XK)
        except RuntimeError:
            cov = np.full((self.n_orbit, self.n_orbit), np.nan)
        converged = not moving
        sol = self._solution(X, lambda g: result.atVector(clk_key[g])[0], lambda a: result.atVector(amb_key[a])[0],
                             cov, steps_total, converged,
                             "" if converged else f"iSAM2: x0 still moving after {final_steps} final updates",
                             t0, {"updates": len(history)}, history=history)
        return sol
