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

from models.propagator import Propagator

from .batch import BatchLeastSquares
from .solution import Solution


class RobustSmoother:
    def __init__(self, model, x0, measurements, gps, robust="huber", k=None, sigma_x0=(100.0, 100.0, 100.0, 0.1, 0.1, 0.1),
                 ambiguity_sigma=1e3, max_iterations=50, t_end=None):
        self.core = BatchLeastSquares(model, x0, measurements, gps=gps, kinds=("gps_code", "gps_phase"),
                                      sigma_x0=sigma_x0, ambiguity_sigma=ambiguity_sigma, t_end=t_end)
        self.model = model
        self.robust = robust.lower()
        self.k = k if k is not None else (1.345 if self.robust == "huber" else 2.3849)
        self.max_iter = max_iterations
        self.n_orbit = 6 + len(self.core.force_params)
        self._cache_key = None
        self.propagations = 0

    def _noise(self, sigma):
        base = gtsam.noiseModel.Isotropic.Sigma(1, float(sigma))
        if self.robust == "none":
            return base
        est = (gtsam.noiseModel.mEstimator.Huber.Create(self.k) if self.robust == "huber"
               else gtsam.noiseModel.mEstimator.Cauchy.Create(self.k))
        return gtsam.noiseModel.Robust.Create(est, base)

    def _evaluate(self, X):
        """Geometric predictions (no clock, no ambiguity) and orbit partials for all rows at x0 = X."""
        key = X.tobytes()
        if key != self._cache_key:
            core = self.core
            core._apply(X)
            traj = Propagator(self.model, **core.prop_kw).propagate(X[:6], core.t_end, variational=True)
            self.propagations += 1
            saved = core.values.copy()
            core.values[:] = 0.0                       # ambiguities and biases out of the prediction
            comp, A = core._predict(traj, np.arange(len(core.meas)))
            core.values[:] = saved
            self._comp, self._A, self._traj = comp, A[:, :self.n_orbit], traj
            self._cache_key = key
        return self._comp, self._A

    def solve(self) -> Solution:
        core = self.core
        m = core.meas
        t0 = time.perf_counter()
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        XK = gtsam.symbol("x", 0)
        X0 = core.values[:self.n_orbit].copy()
        values.insert(XK, X0)
        sig = np.where(np.isfinite(core.sig0[:self.n_orbit]), core.sig0[:self.n_orbit],
                       1e6 * np.maximum(np.abs(X0), 1.0))
        graph.add(gtsam.PriorFactorVector(XK, core.apriori[:self.n_orbit], gtsam.noiseModel.Diagonal.Sigmas(sig)))
        # initial ambiguities (phase - code) and clocks (median code - geometry per epoch)
        traj = Propagator(self.model, **core.prop_kw).propagate(X0[:6], core.t_end, variational=False)
        core._initialise_ambiguities(traj)
        comp, _ = self._evaluate(X0)
        amb_key = {}
        for a, col in core.arc_col.items():
            amb_key[a] = gtsam.symbol("a", a)
            values.insert(amb_key[a], np.array([core.values[col]]))
            graph.add(gtsam.PriorFactorVector(amb_key[a], np.array([core.values[col]]),
                                              gtsam.noiseModel.Isotropic.Sigma(1, core.amb_sigma)))
        clk_key = {}
        code = m.kind == "gps_code"
        for g in range(core.n_clocks):
            rows = np.nonzero((core.clock_group == g) & code)[0]
            c0 = float(np.median(m.value[rows] - comp[rows])) if rows.size else 0.0
            clk_key[g] = gtsam.symbol("c", g)
            values.insert(clk_key[g], np.array([c0]))
        solver = self

        def make(i, keys, with_amb):
            z = float(m.value[i])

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
            return err

        for i in range(len(m)):
            keys = [XK, clk_key[int(core.clock_group[i])]]
            with_amb = m.kind[i] == "gps_phase"
            if with_amb:
                keys.append(amb_key[int(m.arc[i])])
            graph.add(gtsam.CustomFactor(self._noise(m.sigma[i]), gtsam.KeyVector(keys), make(i, keys, with_amb)))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.max_iter)
        params.setRelativeErrorTol(1e-7)
        opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        result = opt.optimize()
        X = result.atVector(XK)
        comp, _ = self._evaluate(X)
        post = np.empty(len(m))
        for i in range(len(m)):
            e = comp[i] + result.atVector(clk_key[int(core.clock_group[i])])[0]
            if m.kind[i] == "gps_phase":
                e += result.atVector(amb_key[int(m.arc[i])])[0]
            post[i] = m.value[i] - e
        try:
            cov = gtsam.Marginals(graph, result).marginalCovariance(XK)
        except RuntimeError:
            cov = np.full((self.n_orbit, self.n_orbit), np.nan)
        # weights the M-estimator gave each row (1: full weight)
        z = np.abs(post) / m.sigma
        w = np.where(z <= self.k, 1.0, self.k / np.maximum(z, 1e-300)) if self.robust == "huber" else \
            1.0 / (1.0 + (z / self.k) ** 2)
        converged = opt.iterations() < self.max_iter
        self._apply_final(X)
        traj = Propagator(self.model, **core.prop_kw).propagate(X[:6], core.t_end)
        return Solution(core.names[:self.n_orbit], X.copy(), core.apriori[:self.n_orbit].copy(), cov, core.rows,
                        m.kind.copy(), post.copy(), post, m.sigma.copy(), np.zeros(len(m), bool),
                        [{"iterations": opt.iterations(), "error": graph.error(result), "propagations": self.propagations,
                          "wall_s": time.perf_counter() - t0}],
                        converged, "" if converged else f"Levenberg-Marquardt stopped after {self.max_iter} iterations",
                        f"factor graph ({self.robust})", traj, extra={"t": m.t.copy(), "weights": w, "measurements": m})

    def _apply_final(self, X):
        self.core._apply(X)
