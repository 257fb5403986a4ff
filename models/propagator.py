"""Numerical propagation of the orbit state with its variational equations.

Integrators
-----------
* ``dop853`` -- adaptive Dormand-Prince 8(5,3) (Hairer's DOP853 tableau) with
  7th-order dense output, built lazily per step when a time inside it is asked
  for.  Error control acts on the orbit state only, so a run with variational
  equations takes exactly the steps of one without.
* ``rkf45`` -- fixed-step Runge-Kutta-Fehlberg 4(5) (5th-order solution), the
  step shortened to land on switching times (the GRM drag-free study's scheme).
* ``abm`` -- fixed-step Adams-Bashforth-Moulton PECE predictor-corrector of
  order ``order`` (default 10, the KSG class of the GRM study, 4 s steps),
  started with DOP853 at tight tolerance.
* Encke formulation (``encke=True``, with dop853 or abm): integrates the
  deviation from an osculating Keplerian reference orbit, rectified when the
  deviation grows.

Every integrator stops exactly at the force model's switch times (burn start
and end, empirical-acceleration interval boundaries) and dop853 also at shadow
boundaries (event functions), then restarts.

The result is a :class:`Trajectory`: ``traj.state(t)`` (6,), ``traj.stm(t)``
(6,6) and ``traj.sensitivity(t)`` (6,p) at any time in the span.

>>> # prop = Propagator(force_model); traj = prop.propagate(x0, 86400.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dc

from .forces import ForceModel, ReentryError

_A = _dc.A[:_dc.N_STAGES, :_dc.N_STAGES]
_B = _dc.B
_C = _dc.C[:_dc.N_STAGES]
_E3 = _dc.E3
_E5 = _dc.E5
_D = _dc.D
_A_EXTRA = _dc.A[_dc.N_STAGES + 1:]
_C_EXTRA = _dc.C[_dc.N_STAGES + 1:]
_NS = _dc.N_STAGES


class PropagationError(RuntimeError):
    pass


# ============================================================================ right-hand sides


class _RHS:
    """y' = f(t, y) for the state (6) plus optional STM (36) and sensitivities.

    Sensitivity columns: the "global" estimated parameters (Cd, Cr, burns, gravity
    coefficients...) and, for piecewise-constant empirical accelerations, only a
    local block for the interval being integrated.  That block starts from zero at
    its interval's start; when the interval ends its value and the STM there are
    stored (``interval_ends``), and a parameter's sensitivity at a later time t is
    composed as Phi(t) Phi(t_end)^-1 S_local(t_end) -- hundreds of interval
    parameters then cost one 6 x n_terms block instead of hundreds of ODEs.
    """

    def __init__(self, model: ForceModel, variational: bool, fast=None):
        from .forces import EmpiricalAcceleration
        self.model = model
        self.fast = fast
        self.variational = variational
        est = model.estimated_parameters() if variational else []
        self.est = est
        self.emp = next((c for c in model.components if isinstance(c, EmpiricalAcceleration)
                         and any(q.estimated for q in c.parameters)), None) if variational else None
        if self.emp is not None:
            if not all(q.estimated for q in self.emp.parameters):
                raise ValueError("empirical accelerations: estimate all interval parameters or none")
            ids = {id(q) for q in self.emp.parameters}
            self.global_idx = [i for i, q in enumerate(est) if id(q) not in ids]
            self.emp_idx = [i for i, q in enumerate(est) if id(q) in ids]
            self.nloc = self.emp.nterms
        else:
            self.global_idx = list(range(len(est)))
            self.emp_idx = []
            self.nloc = 0
        self.global_params = [est[i] for i in self.global_idx]
        self.pg = len(self.global_idx)
        self.p = self.pg + self.nloc                    # integrated sensitivity columns
        self.n = 6 + (36 + 6 * self.p if variational else 0)
        self.interval_ends = {}                         # interval k -> (t_end, Phi(t_end), S_local(t_end))
        self._current = None

    def _interval(self, t):
        return self.emp._interval(self.model.switch_clock(t)) if self.emp is not None else -1

    def segment_start(self, a, b, y):
        """Called by the integrators at each segment start: close / reset the local block."""
        if self.emp is None or not self.variational:
            return y
        k = self.emp._interval(0.5 * (a + b))
        if k != self._current:
            X = y[6:].reshape(6, 6 + self.p)
            if self._current is not None and self._current >= 0:
                self.interval_ends[self._current] = (a, X[:, :6].copy(), X[:, 6 + self.pg:].copy())
            y = y.copy()
            y[6:].reshape(6, 6 + self.p)[:, 6 + self.pg:] = 0.0
            self._current = k
        return y

    def segment_end(self, t, y):
        """Called after the last segment: close the open interval too."""
        if self.emp is not None and self.variational and self._current is not None and self._current >= 0:
            X = y[6:].reshape(6, 6 + self.p)
            self.interval_ends.setdefault(self._current, (t, X[:, :6].copy(), X[:, 6 + self.pg:].copy()))

    def __call__(self, t, y):
        r, v = y[0:3], y[3:6]
        fast = self.fast
        if fast is not None:
            self.model._check(t, r, v)
            self.model.evaluations += 1
        if not self.variational:
            out = np.empty(6)
            out[0:3] = v
            out[3:6] = fast.acceleration(t, r, v) if fast is not None else self.model.acceleration(t, r, v)
            return out
        k = self._interval(t)
        needed = self.global_params + (self.emp.parameters[k * self.nloc:(k + 1) * self.nloc] if k >= 0 else [])
        if fast is not None:
            a, Ar, Av, Ap = fast.partials(t, r, v, needed)
        else:
            a, Ar, Av, Ap_all = self.model.partials(t, r, v)
            pos = {id(q): i for i, q in enumerate(self.est)}
            Ap = Ap_all[:, [pos[id(q)] for q in needed]] if needed else np.zeros((3, 0))
        p = self.p
        out = np.empty(self.n)
        out[0:3] = v
        out[3:6] = a
        # Phi (6x6) and S (6xp) as one 6 x (6+p) block: d/dt [Phi S] = F [Phi S] + [0 | G]
        X = y[6:].reshape(6, 6 + p)
        dX = np.empty((6, 6 + p))
        dX[0:3] = X[3:6]
        dX[3:6] = Ar @ X[0:3] + Av @ X[3:6]
        if p:
            dX[3:6, 6:6 + Ap.shape[1]] += Ap
        out[6:] = dX.ravel()
        return out


def _initial_variational(y0, p):
    X = np.zeros((6, 6 + p))
    X[:, :6] = np.eye(6)
    return np.concatenate([y0, X.ravel()])


# ============================================================================ trajectory


@dataclass
class _Step:
    t0: float
    h: float
    y0: np.ndarray
    y1: np.ndarray
    f0: np.ndarray
    f1: np.ndarray
    K: np.ndarray | None = None        # dop853 stages (for dense output)
    F: np.ndarray | None = None        # dense-output coefficients (lazy)


class Trajectory:
    """Interpolating result of a propagation (possibly backwards in time).

    Times are seconds past the force model's epoch.  ``state(t)`` works for
    scalars and arrays; ``stm``, ``sensitivity`` when variational equations were
    integrated; ``parameter_names`` lists the sensitivity columns.
    """

    def __init__(self, rhs: _RHS, steps: list[_Step], method: str, epoch, parameter_names=()):
        self._rhs = rhs
        self.steps = steps
        self.method = method
        self.epoch = epoch
        self.parameter_names = list(parameter_names)
        self.variational = rhs.variational
        t0s = np.array([s.t0 for s in steps])
        t1s = np.array([s.t0 + s.h for s in steps])
        self.forward = steps[0].h > 0
        self.t_start = float(t0s[0])
        self.t_end = float(t1s[-1])
        self._t0s = t0s if self.forward else -t0s
        self.evaluations = 0

    @property
    def span(self):
        return self.t_start, self.t_end

    def _find(self, t):
        tt = t if self.forward else -t
        lo, hi = (self.t_start, self.t_end) if self.forward else (self.t_end, self.t_start)
        if t < lo - 1e-9 or t > hi + 1e-9:
            raise ValueError(f"time {t:.3f} s is outside the trajectory span [{lo:.3f}, {hi:.3f}] s")
        k = int(np.searchsorted(self._t0s, tt, side="right") - 1)
        return min(max(k, 0), len(self.steps) - 1)

    def _dense(self, s: _Step):
        if s.F is None:
            if s.K is None:
                s.F = "hermite"
                return s.F
            K = np.empty((_dc.N_STAGES + 4, s.y0.size))
            K[:_NS + 1] = s.K
            h = s.h
            for i, (a, c) in enumerate(zip(_A_EXTRA, _C_EXTRA), start=_NS + 1):
                dy = (K[:i].T @ a[:i]) * h
                K[i] = self._rhs(s.t0 + c * h, s.y0 + dy)
            F = np.empty((_dc.INTERPOLATOR_POWER, s.y0.size))
            dy = s.y1 - s.y0
            F[0] = dy
            F[1] = h * s.f0 - dy
            F[2] = 2 * dy - h * (s.f1 + s.f0)
            F[3:] = h * (_D @ K)
            s.F = F
            s.K = None          # stages no longer needed
        return s.F

    def _eval_step(self, s: _Step, t):
        x = (t - s.t0) / s.h
        F = self._dense(s)
        if isinstance(F, str):
            return _hermite5(s, x)
        y = np.zeros_like(s.y0)
        for i, f in enumerate(reversed(F)):
            y += f
            y *= x if i % 2 == 0 else (1 - x)
        return y + s.y0

    def full(self, t):
        """Full integrated vector (state + variational) at scalar t."""
        s = self.steps[self._find(float(t))]
        if t == s.t0:
            return s.y0.copy()
        if t == s.t0 + s.h:
            return s.y1.copy()
        return self._eval_step(s, float(t))

    def state(self, t):
        """State (6,) at a scalar time, or (N,6) at an array of times (vectorised)."""
        t = np.asarray(t, float)
        if t.ndim == 0:
            return self.full(float(t))[:6]
        return self.full_many(t)[:, :6]

    def full_many(self, t, columns=None):
        """Integrated vector at many times at once: per-step dense polynomials evaluated together."""
        t = np.asarray(t, float).ravel()
        cols = slice(None) if columns is None else columns
        tt = t if self.forward else -t
        lo, hi = (self.t_start, self.t_end) if self.forward else (self.t_end, self.t_start)
        if t.size and (t.min() < lo - 1e-9 or t.max() > hi + 1e-9):
            bad = t[(t < lo - 1e-9) | (t > hi + 1e-9)][0]
            raise ValueError(f"time {bad:.3f} s is outside the trajectory span [{lo:.3f}, {hi:.3f}] s")
        k = np.clip(np.searchsorted(self._t0s, tt, side="right") - 1, 0, len(self.steps) - 1)
        n = self.steps[0].y0[cols].size
        out = np.empty((t.size, n))
        uk, inv = np.unique(k, return_inverse=True)
        dense = [self._dense(self.steps[kk]) for kk in uk]
        is_dop = np.array([not isinstance(F, str) for F in dense])
        if np.any(is_dop):
            sel = np.nonzero(is_dop[inv])[0]
            pos = np.cumsum(is_dop) - 1                           # index among dense steps
            F_all = np.stack([F[:, cols] for F in dense if not isinstance(F, str)])   # (m, 7, n)
            t0 = np.array([self.steps[kk].t0 for kk in uk[is_dop]])
            h = np.array([self.steps[kk].h for kk in uk[is_dop]])
            y0 = np.stack([self.steps[kk].y0[cols] for kk in uk[is_dop]])
            j = pos[inv[sel]]
            x = (t[sel] - t0[j]) / h[j]
            y = np.zeros((sel.size, n))
            for i in range(F_all.shape[1]):
                y += F_all[j, F_all.shape[1] - 1 - i]
                y *= (x if i % 2 == 0 else (1 - x))[:, None]
            out[sel] = y + y0[j]
        for q in np.nonzero(~is_dop)[0]:                          # fixed-step integrators: quintic Hermite
            s = self.steps[uk[q]]
            sel = np.nonzero(inv == q)[0]
            out[sel] = np.array([_hermite5(s, xi)[cols] for xi in (t[sel] - s.t0) / s.h])
        return out

    def __call__(self, t):
        return self.state(t)

    def _X(self, t):
        if not self.variational:
            raise ValueError("this trajectory was propagated without variational equations")
        return self.full(float(t))[6:].reshape(6, -1)

    def stm(self, t):
        return self._X(t)[:, :6]

    def sensitivity(self, t):
        """d state(t) / d parameters, (6, p) in ``parameter_names`` order (piecewise blocks composed)."""
        return self.measurement_partials(np.full(6, float(t)), np.eye(6))[:, 6:]

    def measurement_partials(self, t, H):
        """H (N,6) w.r.t. the state at times t (N,) -> (N, 6 + p): w.r.t. the initial state and
        the estimated parameters (``parameter_names`` order), composing piecewise blocks."""
        if not self.variational:
            raise ValueError("this trajectory was propagated without variational equations")
        rhs = self._rhs
        t = np.asarray(t, float)
        H = np.asarray(H, float)
        X = self.full_many(t)[:, 6:].reshape(t.size, 6, 6 + rhs.p)
        HX = np.einsum("ni,nij->nj", H, X)                     # (N, 6 + p_integrated)
        n_est = len(rhs.est)
        out = np.zeros((t.size, 6 + n_est))
        out[:, :6] = HX[:, :6]
        for j, i in enumerate(rhs.global_idx):
            out[:, 6 + i] = HX[:, 6 + j]
        if rhs.emp is not None:
            nl = rhs.nloc
            HPhi = HX[:, :6]
            local = HX[:, 6 + rhs.pg:]
            for k, (a, b) in enumerate(rhs.emp.intervals):
                cols = [6 + i for i in rhs.emp_idx[k * nl:(k + 1) * nl]]
                inside = (t >= a) & (t < b) if self.forward else (t <= b) & (t > a)
                out[np.ix_(inside, cols)] = local[inside]
                end = rhs.interval_ends.get(k)
                if end is not None:
                    t_end, phi_end, s_end = end
                    after = (t >= t_end) & ~inside if self.forward else (t <= t_end) & ~inside
                    if np.any(after):
                        psi = np.linalg.solve(phi_end, s_end)       # Phi(t_end)^-1 S_local(t_end)
                        out[np.ix_(after, cols)] = HPhi[after] @ psi
        return out

    def sample(self, step: float):
        """(times, states) on a regular grid from start to end inclusive."""
        n = int(math.floor(abs(self.t_end - self.t_start) / step + 1e-9))
        ts = self.t_start + np.sign(self.t_end - self.t_start) * step * np.arange(n + 1)
        return ts, self.state(ts)

    @property
    def final_state(self):
        return self.steps[-1].y1[:6].copy()

    @property
    def final(self):
        return self.steps[-1].y1.copy()


class SampledTrajectory:
    """A trajectory known at sample times (an ephemeris file): Lagrange interpolation.

    ``order`` points (default 10) around each time; positions and velocities are
    interpolated separately.  Same ``state``/``span`` interface as :class:`Trajectory`.
    """

    def __init__(self, t, states, order: int = 10, epoch=None):
        t = np.asarray(t, float)
        x = np.asarray(states, float)
        if t.ndim != 1 or x.shape != (t.size, 6):
            raise ValueError("SampledTrajectory needs times (N,) and states (N,6)")
        if t.size < order:
            raise ValueError(f"SampledTrajectory needs at least {order} samples, got {t.size}")
        if np.any(np.diff(t) <= 0):
            raise ValueError("SampledTrajectory: sample times must increase strictly")
        self.t, self.x, self.order, self.epoch = t, x, order, epoch
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self.variational = False

    @property
    def span(self):
        return self.t_start, self.t_end

    def state(self, tq):
        tq = np.asarray(tq, float)
        scalar = tq.ndim == 0
        tq = np.atleast_1d(tq)
        if tq.min() < self.t_start - 1e-9 or tq.max() > self.t_end + 1e-9:
            raise ValueError(f"time outside the ephemeris span [{self.t_start:.3f}, {self.t_end:.3f}] s")
        m = self.order
        i0 = np.clip(np.searchsorted(self.t, tq) - m // 2, 0, self.t.size - m)
        idx = i0[:, None] + np.arange(m)[None, :]
        tn = self.t[idx]                                   # (N, m)
        w = np.ones_like(tn)
        for j in range(m):
            for k in range(m):
                if j != k:
                    w[:, j] *= (tq - tn[:, k]) / (tn[:, j] - tn[:, k])
        out = np.einsum("nm,nmk->nk", w, self.x[idx])
        return out[0] if scalar else out

    def __call__(self, t):
        return self.state(t)


def _hermite5(s: _Step, x):
    """Quintic Hermite on (y, y', y'') from the step ends (fixed-step integrators).

    Positions use r, v, a at both ends; velocities the derivative of the same
    polynomial (plus the cubic Hermite of v with a for the remaining components).
    """
    h = s.h
    y0, y1, f0, f1 = s.y0, s.y1, s.f0, s.f1
    # cubic Hermite for every component using y and f
    h00 = 2 * x ** 3 - 3 * x ** 2 + 1
    h10 = x ** 3 - 2 * x ** 2 + x
    h01 = -2 * x ** 3 + 3 * x ** 2
    h11 = x ** 3 - x ** 2
    y = h00 * y0 + h10 * h * f0 + h01 * y1 + h11 * h * f1
    # positions: quintic with accelerations (f[3:6] is the acceleration = r'')
    p0, p1 = y0[0:3], y1[0:3]
    v0, v1 = y0[3:6], y1[3:6]
    a0, a1 = f0[3:6], f1[3:6]
    H0 = 1 - 10 * x ** 3 + 15 * x ** 4 - 6 * x ** 5
    H1 = x - 6 * x ** 3 + 8 * x ** 4 - 3 * x ** 5
    H2 = 0.5 * x ** 2 - 1.5 * x ** 3 + 1.5 * x ** 4 - 0.5 * x ** 5
    H3 = 10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5
    H4 = -4 * x ** 3 + 7 * x ** 4 - 3 * x ** 5
    H5 = 0.5 * x ** 3 - x ** 4 + 0.5 * x ** 5
    y[0:3] = H0 * p0 + H1 * h * v0 + H2 * h * h * a0 + H3 * p1 + H4 * h * v1 + H5 * h * h * a1
    dH0 = (-30 * x ** 2 + 60 * x ** 3 - 30 * x ** 4) / h
    dH1 = 1 - 18 * x ** 2 + 32 * x ** 3 - 15 * x ** 4
    dH2 = h * (x - 4.5 * x ** 2 + 6 * x ** 3 - 2.5 * x ** 4)
    dH3 = (30 * x ** 2 - 60 * x ** 3 + 30 * x ** 4) / h
    dH4 = -12 * x ** 2 + 28 * x ** 3 - 15 * x ** 4
    dH5 = h * (1.5 * x ** 2 - 4 * x ** 3 + 2.5 * x ** 4)
    y[3:6] = dH0 * p0 + dH1 * v0 + dH2 * a0 + dH3 * p1 + dH4 * v1 + dH5 * a1
    return y


# ============================================================================ propagator


@dataclass
class Propagator:
    """Propagates a state with a :class:`ForceModel`.

    ``method``: "dop853" (adaptive; ``rtol``, ``atol`` on positions [m] -- velocities
    scaled by 1e-3 -- and ``h_max``, by default period / (degree + 30),
    because high-degree fields alias into the error estimate), "rkf45" (fixed ``step``), "abm" (fixed
    ``step``, ``order``).  ``encke=True`` integrates the deviation from a
    Keplerian reference (dop853 and abm).  ``events=False`` skips shadow events.
    ``fast=False`` evaluates the Python reference components instead of the
    compiled kernel (same results, slower).
    """
    model: ForceModel
    method: str = "dop853"
    rtol: float = 1e-12
    atol: float = 1e-4
    h_max: float | None = None
    h_min: float = 1e-6
    step: float = 30.0
    order: int = 10
    encke: bool = False
    events: bool = True
    fast: bool = True
    max_steps: int = 2_000_000
    stats: dict = field(default_factory=dict)

    def propagate(self, x0, t_end: float, t_start: float = 0.0, variational: bool = False, progress=None) -> Trajectory:
        x0 = np.asarray(x0, float)
        if x0.shape != (6,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"initial state must be 6 finite numbers, got {x0}")
        if t_end == t_start:
            raise ValueError("propagation span is empty")
        if self.h_max is None:
            self.h_max = default_max_step(self.model, x0)
        fast = self.model.prepare(t_start, t_end) if self.fast else None
        rhs = _RHS(self.model, variational, fast)
        y0 = _initial_variational(x0, rhs.p) if variational else x0.copy()
        n0 = self.model.evaluations
        self.stats = {}
        m = self.method.lower()
        if self.encke:
            from .encke import propagate_encke
            steps = propagate_encke(self, rhs, y0, t_start, t_end, progress)
        elif m == "dop853":
            steps = self._dop853(rhs, y0, t_start, t_end, progress)
        elif m == "rkf45":
            steps = self._fixed(rhs, y0, t_start, t_end, _rkf45_step, progress)
        elif m == "abm":
            from .multistep import propagate_abm
            steps = propagate_abm(self, rhs, y0, t_start, t_end, progress)
        else:
            raise ValueError(f"unknown integrator {self.method!r}: use dop853, rkf45 or abm")
        names = [p.name for p in self.model.estimated_parameters()] if variational else []
        traj = Trajectory(rhs, steps, m, self.model.epoch, names)
        traj.evaluations = self.model.evaluations - n0
        self.stats.update({"steps": len(steps), "evaluations": traj.evaluations})
        return traj

    # ------------------------------------------------------------------ helpers
    def _segments(self, t0, t1):
        """Split [t0, t1] at the model's switch times; while a segment is being integrated
        the model knows it (``model.segment``), see :meth:`ForceModel.switch_clock`."""
        lo, hi = min(t0, t1), max(t0, t1)
        cuts = [s for s in self.model.switch_times() if lo < s < hi]
        pts = [t0] + (cuts if t1 > t0 else cuts[::-1]) + [t1]
        for seg in zip(pts[:-1], pts[1:]):
            self.model.segment = seg
            yield seg
        self.model.segment = None

    def _scale(self, y):
        n = y.size
        sc = np.empty(6)
        sc[0:3] = self.atol + self.rtol * np.abs(y[0:3])
        sc[3:6] = self.atol * 1e-3 + self.rtol * np.abs(y[3:6])
        return sc, n

    # ------------------------------------------------------------------ DOP853
    def _dop853(self, rhs, y0, t_start, t_end, progress):
        steps: list[_Step] = []
        y = y0
        events = self.model.events() if self.events else []
        h_guess = None
        for a, b in self._segments(t_start, t_end):
            y = rhs.segment_start(a, b, y)
            y, h_guess = self._dop853_segment(rhs, y, a, b, steps, events, h_guess, progress)
        rhs.segment_end(t_end, y)
        return steps

    def _dop853_segment(self, rhs, y, t, t_end, steps, events, h, progress, encke=None):
        """One segment without switch times inside.  With ``encke`` (an
        :class:`models.encke._EnckeRHS`), ``rhs`` is the deviation equation, y the
        deviation, and steps are stored as full states (Hermite interpolation)."""
        direction = 1.0 if t_end > t else -1.0
        full = (lambda tt, yy: yy) if encke is None else encke.full
        f = rhs(t, y)
        if h is None:
            h = min(self.h_max, 60.0)
        h = min(abs(h), self.h_max, abs(t_end - t))
        g_prev = self._gvals(events, t, full(t, y)) if events else None
        K = np.empty((_NS + 1, y.size))
        f_full = f if encke is None else encke.rhs(t, full(t, y))
        while direction * (t_end - t) > 1e-12:
            if len(steps) > self.max_steps:
                raise PropagationError(f"more than {self.max_steps} steps: stopping at t = {t:.3f} s")
            h = min(h, abs(t_end - t))
            last = h >= abs(t_end - t) * (1 - 1e-12)
            while True:
                hs = (t_end - t) if last else direction * h
                y_new, f_new, err = _dop853_step(rhs, t, y, f, hs, K, self._scale(y)[0])
                if err <= 1.0:
                    fac = 10.0 if err == 0 else min(10.0, 0.9 * err ** (-1 / 8))
                    break
                h = abs(hs) * max(0.2, 0.9 * err ** (-1 / 8))
                last = False
                if h < self.h_min:
                    raise PropagationError(f"step size underflow at t = {t:.3f} s (h = {h:.3e} s)")
            # events: sign change of a shadow function inside the step -> shorten the step to the root
            if events:
                g_new = self._gvals(events, t + hs, full(t + hs, y_new))
                crossed = [i for i, (g0, g1) in enumerate(zip(g_prev, g_new)) if g0 * g1 < 0]
                if crossed:
                    dense = Trajectory(rhs, [_Step(t, hs, y.copy(), y_new, f.copy(), f_new, K.copy())], "dop853", None)
                    at = lambda tt: full(tt, dense.full(tt))     # noqa: E731
                    roots = [(self._locate(events[i], at, t, t + hs), i) for i in crossed]
                    t_root, i_root = min(roots, key=lambda ri: direction * (ri[0] - t))
                    hs_root = t_root - t
                    if direction * hs_root > 1e-9 and direction * (t + hs - t_root) > 1e-9:
                        hs = hs_root
                        y_new, f_new, _ = _dop853_step(rhs, t, y, f, hs, K, None)
                        last = False
                        g_root = self._gvals(events, t + hs, full(t + hs, y_new))
                        g_root[i_root] = g_new[i_root]      # this function has crossed
                        g_new = g_root
                        self.stats["events"] = self.stats.get("events", 0) + 1
                g_prev = g_new
            if encke is None:
                steps.append(_Step(t, hs, y.copy(), y_new, f.copy(), f_new, K.copy()))
            else:
                y1f = full(t + hs, y_new)
                f1_full = encke.rhs(t + hs, y1f)
                steps.append(_Step(t, hs, full(t, y), y1f, f_full, f1_full))
                f_full = f1_full
            t, y, f = t + hs, y_new, f_new
            if not last:
                h = min(abs(hs) * fac, self.h_max)
            if encke is not None and encke.needs_rectification(y):
                y = encke.rectify(t, full(t, y))
                f = rhs(t, y)
            if progress is not None:
                progress(t)
        return (y if encke is None else full(t, y)), h

    def _gvals(self, events, t, y):
        env = self.model.environment(t, y[0:3], y[3:6])
        return [g(t, y[0:3], y[3:6], env) for g in events]

    def _locate(self, g, state_at, ta, tb):
        def gv(tt):
            yy = state_at(tt)
            return g(tt, yy[0:3], yy[3:6], self.model.environment(tt, yy[0:3], yy[3:6]))
        ga, gb = gv(ta), gv(tb)
        if ga * gb > 0:
            return tb
        for _ in range(100):          # Illinois variant of regula falsi, on the dense output
            if abs(tb - ta) < 1e-7 or gb == 0.0:
                break
            tm = tb - gb * (tb - ta) / (gb - ga)
            gm = gv(tm)
            if gm * gb < 0:
                ta, ga = tb, gb
            else:
                ga *= 0.5
            tb, gb = tm, gm
        return tb

    # ------------------------------------------------------------------ fixed step
    def _fixed(self, rhs, y0, t_start, t_end, stepper, progress):
        steps = []
        y = y0
        for a, b in self._segments(t_start, t_end):
            y = rhs.segment_start(a, b, y)
            t = a
            f = rhs(t, y)
            direction = 1.0 if b > a else -1.0
            while direction * (b - t) > 1e-12:
                hs = direction * min(self.step, abs(b - t))
                y_new = stepper(rhs, t, y, f, hs)
                f_new = rhs(t + hs, y_new)
                steps.append(_Step(t, hs, y.copy(), y_new, f, f_new))
                t, y, f = t + hs, y_new, f_new
                if progress is not None:
                    progress(t)
        return steps


def propagate_together(items, t_end: float, t_start: float = 0.0, variational: bool = False, progress=None):
    """Propagate several satellites over one span: ``items`` is a list of
    (Propagator, x0) pairs, one force model per spacecraft; returns the list of
    Trajectories (same span, each interpolable anywhere in it).

    The satellites' dynamics are independent, so each is integrated with its own
    steps; measurements between them (inter-satellite range, one-way Doppler)
    interpolate both trajectories at the times they need.
    """
    return [prop.propagate(x0, t_end, t_start=t_start, variational=variational, progress=progress)
            for prop, x0 in items]


def default_max_step(model: ForceModel, x0) -> float:
    """period / (N + 30) for a degree-N field (at most 300 s).

    A degree-N field has wavelengths down to period/N along the orbit; with
    steps near that, DOP853's error estimate aliases and a nominal 1 mm
    tolerance can leave metres of error after a day.  The rule is empirical,
    from one-day LEO runs against 20 s-step references: 0.3 mm at N = 30
    (95 s), 0.1 mm at N = 120 (38 s); N = 30 at 170 s left 0.54 m.
    """
    from .forces import EarthGravity
    degrees = [c.field.degree for c in model.components if isinstance(c, EarthGravity)]
    gm = next((c.field.gm for c in model.components if isinstance(c, EarthGravity)), 3.986004415e14)
    r = np.linalg.norm(x0[:3])
    v2 = float(x0[3:] @ x0[3:])
    inv_a = 2.0 / r - v2 / gm
    period = 2 * math.pi * math.sqrt(1.0 / inv_a ** 3 / gm) if inv_a > 0 else 1e4
    n = max(degrees) if degrees else 0
    return min(300.0, period / (n + 30))


def _dop853_step(rhs, t, y, f, h, K, scale):
    K[0] = f
    for s in range(1, _NS):
        dy = (K[:s].T @ _A[s, :s]) * h
        K[s] = rhs(t + _C[s] * h, y + dy)
    y_new = y + h * (K[:_NS].T @ _B)
    f_new = rhs(t + h, y_new)
    K[_NS] = f_new
    if scale is None:
        return y_new, f_new, 0.0
    err5 = (K[:, :6].T @ _E5) / scale
    err3 = (K[:, :6].T @ _E3) / scale
    e5 = float(err5 @ err5)
    e3 = float(err3 @ err3)
    if e5 == 0.0 and e3 == 0.0:
        return y_new, f_new, 0.0
    err = abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * 6)
    return y_new, f_new, err


# Runge-Kutta-Fehlberg 4(5) tableau (Fehlberg 1969), 5th-order solution propagated
_F_A = [[], [1 / 4], [3 / 32, 9 / 32], [1932 / 2197, -7200 / 2197, 7296 / 2197],
        [439 / 216, -8, 3680 / 513, -845 / 4104], [-8 / 27, 2, -3544 / 2565, 1859 / 4104, -11 / 40]]
_F_C = [0, 1 / 4, 3 / 8, 12 / 13, 1, 1 / 2]
_F_B5 = [16 / 135, 0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55]


def _rkf45_step(rhs, t, y, f, h):
    k = [f]
    for s in range(1, 6):
        dy = sum(a * kk for a, kk in zip(_F_A[s], k))
        k.append(rhs(t + _F_C[s] * h, y + h * dy))
    return y + h * sum(b * kk for b, kk in zip(_F_B5, k))
