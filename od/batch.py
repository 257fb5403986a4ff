"""Batch weighted least squares: orbit state, force-model and measurement parameters.

Global parameters: the epoch state, the force model's estimated parameters
(Cd, Cr, empirical accelerations, burn dv, gravity coefficients, in the model's
order), one float ambiguity per GPS phase arc, one range bias per SLR station
when asked.  GPS receiver clocks (one per epoch, common to the code and phase of
that epoch) are eliminated epoch by epoch: the rows of an epoch are projected
onto the complement of the clock column (the exact Schur complement of a
parameter with no a-priori), so the 2,880 clocks of a day never form a matrix.
The normal equations are accumulated in chunks of rows with a-priori information,
iterated (Gauss-Newton) to convergence with n-sigma editing.  An unobservable or
ill-conditioned system raises :class:`Unobservable` naming the parameters.
"""
from __future__ import annotations

import time

import numpy as np

from measurements.container import Measurements
from measurements.models import gps_range, navigation_solution, slr_range
from measurements.slr import load_stations
from models.propagation import Propagator

from .solution import Solution

NAV_KINDS = ("nav_x", "nav_y", "nav_z", "nav_vx", "nav_vy", "nav_vz")


class Unobservable(np.linalg.LinAlgError):
    """The normal matrix is singular or ill-conditioned; ``names`` lists the culprits."""

    def __init__(self, names, detail):
        self.names = names
        super().__init__(f"normal matrix is singular or ill-conditioned ({detail}); unobservable or nearly so: "
                         + ", ".join(names))


class BatchLeastSquares:
    """``BatchLeastSquares(model, x0, measurements, gps=..., ...).solve()`` -> Solution.

    ``sigma_x0``: a-priori sigmas of the epoch state (6,); the force-model
    parameters use their own ``Parameter.sigma`` (inf: no a-priori).
    ``ambiguity_sigma``: a-priori sigma of the phase ambiguities [m].
    """

    def __init__(self, model, x0, measurements: Measurements, gps=None, propagator_kw=None,
                 sigma_x0=(100.0, 100.0, 100.0, 0.1, 0.1, 0.1), ambiguity_sigma=1e3, slr_bias_sigma=None,
                 edit_sigma=5.0, max_iterations=10, tolerance=1e-3, t_end=None, kinds=None, satellite=None,
                 chunk=6000, progress=None, state="cartesian"):
        self.model = model
        self.state = state.lower()
        if self.state not in ("cartesian", "equinoctial"):
            raise ValueError("state must be 'cartesian' or 'equinoctial'")
        self.gm = next((c.field.gm for c in model.components if hasattr(c, "field")), 3.986004415e14)
        x0 = np.asarray(x0, float)
        if self.state == "equinoctial":
            from models.elements import cartesian_to_equinoctial
            x0 = cartesian_to_equinoctial(x0, self.gm)
            if tuple(sigma_x0) == (100.0, 100.0, 100.0, 0.1, 0.1, 0.1):
                sigma_x0 = (100.0, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4)      # a [m], h, k, p, q, lambda [rad]
        self.x0 = x0
        kinds = kinds or ("gps_code", "gps_phase", "slr_range") + NAV_KINDS
        m = measurements.select(kind=[k for k in kinds if k in set(measurements.kind)])
        if satellite is not None:
            m = m.select(sat=satellite)
        self.meas = m.sorted()
        self.rows = np.arange(len(self.meas))
        if not len(self.meas):
            raise ValueError("no measurements of the kinds this estimator uses")
        self.gps = gps
        if gps is None and np.any(np.isin(self.meas.kind, ["gps_code", "gps_phase"])):
            raise ValueError("GPS measurements need the GPS constellation (gps=...)")
        self.prop_kw = dict(propagator_kw or {})
        self.sigma_x0 = np.asarray(sigma_x0, float)
        self.amb_sigma = ambiguity_sigma
        self.slr_bias_sigma = slr_bias_sigma
        self.edit_sigma = edit_sigma
        self.max_iter = max_iterations
        self.tol = tolerance
        self.t_end = t_end if t_end is not None else float(self.meas.t.max()) + 1.0
        self.chunk = chunk
        self.progress = progress
        self._setup_parameters()

    # ------------------------------------------------------------ parameters
    def _setup_parameters(self):
        m = self.meas
        self.force_params = self.model.estimated_parameters()
        names = (["x", "y", "z", "vx", "vy", "vz"] if self.state == "cartesian" else
                 ["a", "h", "k", "p", "q", "lambda"]) + [p.name for p in self.force_params]
        apriori = list(self.x0) + [p.value for p in self.force_params]
        sig = list(self.sigma_x0) + [p.sigma for p in self.force_params]
        phase = m.kind == "gps_phase"
        self.arcs = np.unique(m.arc[phase])
        self.arc_col = {}
        for a in self.arcs:
            self.arc_col[int(a)] = len(names)
            names.append(f"amb[{int(a)}]")
            apriori.append(0.0)
            sig.append(self.amb_sigma)
        self.bias_col = {}
        if self.slr_bias_sigma is not None:
            for st in np.unique(m.other[m.kind == "slr_range"]):
                self.bias_col[st] = len(names)
                names.append(f"slr_bias[{st}]")
                apriori.append(0.0)
                sig.append(self.slr_bias_sigma)
        self.names = names
        self.apriori = np.array(apriori, float)
        self.sig0 = np.array(sig, float)
        # ambiguity starting values from the data: mean(phase - code) per arc is done on the first iteration
        self.values = self.apriori.copy()
        self._amb_init = True
        # clock groups: GPS rows of the same epoch (and satellite)
        gps_rows = np.isin(m.kind, ["gps_code", "gps_phase"])
        keys = np.where(gps_rows, np.round(m.t, 6), np.nan)
        self.clock_group = np.full(len(m), -1, np.int64)
        if gps_rows.any():
            uk, inv = np.unique(keys[gps_rows], return_inverse=True)
            self.clock_group[gps_rows] = inv
            self.n_clocks = uk.size
            self.clock_times = uk
        else:
            self.n_clocks = 0
            self.clock_times = np.zeros(0)
        self.stations = load_stations() if np.any(m.kind == "slr_range") else {}

    def _apply(self, values):
        for k, p in enumerate(self.force_params):
            p.set(values[6 + k])

    def cartesian(self, values=None):
        """Cartesian epoch state of the (current) estimate; sets ``self._J`` = d cartesian / d state."""
        v = self.values if values is None else values
        if self.state == "cartesian":
            self._J = np.eye(6)
            return v[:6].copy()
        from models.elements import equinoctial_to_cartesian
        eq = v[:6]
        J = np.empty((6, 6))
        steps = np.array([1.0, 1e-7, 1e-7, 1e-7, 1e-7, 1e-7])
        for i in range(6):
            d = np.zeros(6)
            d[i] = steps[i]
            J[:, i] = (equinoctial_to_cartesian(eq + d, self.gm) - equinoctial_to_cartesian(eq - d, self.gm)) / (2 * steps[i])
        self._J = J
        return equinoctial_to_cartesian(eq, self.gm)

    # ------------------------------------------------------------ models
    def _predict(self, traj, sel, partials=True):
        """Computed values and (rows x n_global) design matrix for measurement rows ``sel``."""
        m = self.meas
        t = m.t[sel]
        kinds = m.kind[sel]
        comp = np.empty(sel.size)
        H = np.zeros((sel.size, 6))
        for kind in dict.fromkeys(kinds):
            kk = np.nonzero(kinds == kind)[0]
            if kind in ("gps_code", "gps_phase"):
                idx = np.array([self.gps.index(p) for p in m.other[sel][kk]])
                g = gps_range(traj, self.gps, t[kk], idx)
                comp[kk] = g["rho"]
                H[kk] = g["H"]
            elif kind == "slr_range":
                for st in dict.fromkeys(m.other[sel][kk]):
                    j = kk[m.other[sel][kk] == st]
                    out = slr_range(traj, self.stations[st], self.model.rotation, t[j])
                    comp[j] = out["value"]
                    H[j] = out["H"]
            elif kind in NAV_KINDS:
                comp_, H_ = navigation_solution(traj, self.model.rotation, t[kk], with_velocity=True)
                c = NAV_KINDS.index(kind)
                comp[kk] = comp_[:, c]
                H[kk] = H_[:, c, :]
            else:
                raise ValueError(f"batch: unsupported measurement kind {kind!r}")
        A = None
        if partials:
            A_orbit = traj.measurement_partials(t, H)            # (rows, 6 + n_force)
            A = np.zeros((sel.size, len(self.names)))
            A[:, :A_orbit.shape[1]] = A_orbit
            if self.state != "cartesian":
                A[:, :6] = A_orbit[:, :6] @ self._J
        ph = np.nonzero(kinds == "gps_phase")[0]
        if ph.size:
            cols = np.array([self.arc_col[int(a)] for a in m.arc[sel][ph]])
            if partials:
                A[ph, cols] = 1.0
            comp[ph] += self.values[cols]
        sl = np.nonzero(kinds == "slr_range")[0]
        if sl.size and self.bias_col:
            cols = np.array([self.bias_col[s] for s in m.other[sel][sl]])
            if partials:
                A[sl, cols] = 1.0
            comp[sl] += self.values[cols]
        return comp, A

    def _eliminate_clocks(self, r, A, w, groups):
        """Project each clock group's rows off its common column (weighted)."""
        g = groups
        ok = g >= 0
        if not ok.any():
            return r, A
        gi = g[ok]
        ng = int(gi.max()) + 1
        sw = np.bincount(gi, weights=w[ok], minlength=ng)
        mr = np.bincount(gi, weights=(w * r)[ok], minlength=ng) / np.where(sw > 0, sw, 1)
        r = r.copy()
        A = A.copy()
        r[ok] -= mr[gi]
        WA = A[ok] * w[ok, None]
        mA = np.zeros((ng, A.shape[1]))
        np.add.at(mA, gi, WA)
        mA /= np.where(sw > 0, sw, 1)[:, None]
        A[ok] -= mA[gi]
        return r, A

    # ------------------------------------------------------------ solve
    def solve(self) -> Solution:
        m = self.meas
        n = len(self.names)
        w_all = 1.0 / m.sigma ** 2
        edited = np.zeros(len(m), bool)
        log = []
        prefit0 = None
        converged = False
        message = ""
        P0 = np.where(np.isfinite(self.sig0), 1.0 / self.sig0 ** 2, 0.0)
        traj = None
        prev_corr = np.inf
        for it in range(1, self.max_iter + 1):
            t_it = time.perf_counter()
            self._apply(self.values)
            prop = Propagator(self.model, **self.prop_kw)
            x_cart = self.cartesian()
            traj = prop.propagate(x_cart, self.t_end, variational=True)
            if self._amb_init:
                self._initialise_ambiguities(traj)
            bounds = self._chunks()
            # pass 1: residuals of every row at the current values
            res_all = np.empty(len(m))
            for a, e in bounds:
                sel = np.arange(a, e)
                res_all[sel] = m.value[sel] - self._predict(traj, sel, partials=False)[0]
            # editing, only once the solution has settled (these residuals are then post-fit):
            # each epoch's clock is the median of its phase (or code) residuals -- robust to the
            # outliers being tested -- and the threshold scales with a robust 1.4826 x median |z|
            previous = edited.copy()
            if prev_corr < max(10 * self.tol, 0.05):
                z = np.abs(self._robust_reduced(res_all)) / m.sigma
                edited = z > self.edit_sigma * max(1.0, 1.4826 * np.median(z))
            # pass 2: normal equations with the clocks eliminated epoch by epoch
            N = np.diag(P0).astype(float)
            b = P0 * (self.apriori - self.values)
            red_all = np.empty(len(m))
            for a, e in bounds:
                sel = np.arange(a, e)
                _, A = self._predict(traj, sel)
                w = np.where(edited[sel], 0.0, w_all[sel])
                g = self.clock_group[sel]
                g0 = g[g >= 0].min() if np.any(g >= 0) else 0
                rr, AA = self._eliminate_clocks(res_all[sel], A, w, g - g0)
                red_all[sel] = rr
                N += AA.T @ (AA * w[:, None])
                b += AA.T @ (w * rr)
            if prefit0 is None:
                prefit0 = red_all.copy()
            dx = self._solve_normal(N, b)
            self.values = self.values + dx
            rms_z = float(np.sqrt(np.mean((red_all[~edited] / m.sigma[~edited]) ** 2)))
            step = np.max(np.abs(dx) / np.where(np.isfinite(self.sig0) & (self.sig0 > 0), self.sig0, 1.0))
            corr = np.abs(self.cartesian() - x_cart)                 # the epoch state's Cartesian correction
            log.append({"iteration": it, "weighted_rms": rms_z, "edited": int(edited.sum()),
                        "max_position_correction_m": float(corr[:3].max()), "max_normalised_correction": float(step),
                        "wall_s": time.perf_counter() - t_it})
            if self.progress:
                self.progress(log[-1])
            if corr[:3].max() < self.tol and prev_corr < max(10 * self.tol, 0.05) and np.array_equal(edited, previous):
                converged = True
                break
            prev_corr = corr[:3].max()
        if not converged:
            message = (f"not converged after {self.max_iter} iterations (last position correction "
                       f"{log[-1]['max_position_correction_m']:.3e} m); returning the last iterate")
        # final residuals and covariance at the solution
        self._apply(self.values)
        traj = Propagator(self.model, **self.prop_kw).propagate(self.cartesian(), self.t_end, variational=True)
        N = np.diag(P0).astype(float)
        post = np.empty(len(m))
        for a, e in self._chunks():
            sel = np.arange(a, e)
            comp, A = self._predict(traj, sel)
            r = m.value[sel] - comp
            w = np.where(edited[sel], 0.0, w_all[sel])
            g = self.clock_group[sel]
            g0 = g[g >= 0].min() if np.any(g >= 0) else 0
            rr, AA = self._eliminate_clocks(r, A, w, g - g0)
            post[sel] = rr
            N += AA.T @ (AA * w[:, None])
        cov = np.linalg.inv(N)
        J = self._J
        cart_cov = J @ cov[:6, :6] @ J.T
        return Solution(self.names, self.values.copy(), self.apriori, cov, self.rows, m.kind.copy(), prefit0, post,
                        m.sigma.copy(), edited, log, converged, message, "batch", traj,
                        extra={"t": m.t.copy(), "other": m.other.copy(), "measurements": m,
                               "eliminated_parameters": self.n_clocks, "state": self.state, "cartesian_state": self.cartesian(),
                               "cartesian_covariance": cart_cov})

    def _robust_reduced(self, r):
        """Residuals minus a per-epoch clock taken as the median of the epoch's phase (else code) residuals."""
        m = self.meas
        out = r.copy()
        g = self.clock_group
        order = np.argsort(g, kind="stable")
        gs = g[order]
        starts = np.searchsorted(gs, np.arange(self.n_clocks))
        ends = np.searchsorted(gs, np.arange(self.n_clocks), side="right")
        is_phase = m.kind[order] == "gps_phase"
        for s, e in zip(starts, ends):
            idx = order[s:e]
            ph = idx[is_phase[s:e]]
            ref = ph if ph.size else idx
            out[idx] = r[idx] - np.median(r[ref])
        return out

    def _chunks(self):
        m = self.meas
        n = len(m)
        bounds = []
        a = 0
        while a < n:
            e = min(a + self.chunk, n)
            while e < n and self.clock_group[e] >= 0 and self.clock_group[e] == self.clock_group[e - 1]:
                e += 1
            bounds.append((a, e))
            a = e
        return bounds

    def phase_minus_code(self, rows=None):
        """Median phase-minus-code difference per phase arc over ``rows`` (default: all): the start
        value of the arc's ambiguity (removes ~100 m biases)."""
        m = self.meas
        rows = np.arange(len(m)) if rows is None else np.asarray(rows)
        code = {(round(m.t[i], 6), m.other[i]): m.value[i] for i in rows[m.kind[rows] == "gps_code"]}
        diffs = {}
        for i in rows[m.kind[rows] == "gps_phase"]:
            c = code.get((round(m.t[i], 6), m.other[i]))
            if c is not None:
                diffs.setdefault(int(m.arc[i]), []).append(m.value[i] - c)
        return {a: float(np.median(d)) for a, d in diffs.items()}

    def _initialise_ambiguities(self, traj):
        """Start each arc's ambiguity from the median phase-minus-code difference."""
        start = self.phase_minus_code()
        for a, col in self.arc_col.items():
            if a in start:
                self.values[col] = start[a]
                self.apriori[col] = self.values[col]
        self._amb_init = False

    def _solve_normal(self, N, b):
        d = np.sqrt(np.diag(N))
        if np.any(d <= 0) or not np.all(np.isfinite(d)):
            bad = [self.names[i] for i in np.nonzero(~(d > 0))[0]]
            raise Unobservable(bad, "zero diagonal")
        Ns = N / np.outer(d, d)
        try:
            L = np.linalg.cholesky(Ns)
        except np.linalg.LinAlgError:
            L = None
        cond = None
        if L is not None:
            diag = np.diag(L)
            cond = (diag.max() / diag.min()) ** 2
        if L is None or cond > 1e14:
            evals, evecs = np.linalg.eigh(Ns)
            weak = evecs[:, np.argmin(evals)]
            culprits = [self.names[i] for i in np.argsort(-np.abs(weak))[:4] if abs(weak[i]) > 0.2]
            raise Unobservable(culprits or [self.names[int(np.argmax(np.abs(weak)))]],
                               f"condition number {evals.max() / max(evals.min(), 1e-300):.1e}")
        y = np.linalg.solve(L, b / d)
        return np.linalg.solve(L.T, y) / d


class SequentialLeastSquares:
    """Operational (ODEM-style) sequential least squares: a batch over the arc so far, updated as data arrive.

    ``update(new_measurements)`` appends the data and re-solves the batch from the previous
    estimate (warm start: state and force parameters), keeping the original a-priori, so the
    result after the last update is the batch solution over everything received.  Each update
    returns the Solution; ``history`` keeps the sequence of estimates.
    """

    def __init__(self, model, x0, gps=None, **batch_kw):
        self.model, self.gps, self.kw = model, gps, batch_kw
        self.x0_apriori = np.asarray(x0, float)
        self.apriori_params = [p.value for p in model.estimated_parameters()]
        self.measurements = None
        self.history = []
        self._start = self.x0_apriori.copy()

    def update(self, new: Measurements) -> Solution:
        self.measurements = new if self.measurements is None else Measurements.concat([self.measurements, new])
        start_params = [p.value for p in self.model.estimated_parameters()]
        bls = BatchLeastSquares(self.model, self._start, self.measurements, gps=self.gps, **self.kw)
        # the a-priori stays the original one; only the starting point moves
        bls.apriori[:6] = self.x0_apriori
        for k, v in enumerate(self.apriori_params):
            bls.apriori[6 + k] = v
        bls.values[6:6 + len(start_params)] = start_params
        sol = bls.solve()
        self._start = sol.values[:6].copy()
        self.history.append({"t_last": float(self.measurements.t.max()), "iterations": len(sol.iterations),
                             "values": sol.values[:6 + len(start_params)].copy()})
        return sol
