"""Trajectories: the interpolating result of a propagation, and sampled ephemerides.

:class:`Trajectory` holds the accepted steps of a propagation and evaluates the
state (and, after a variational propagation, the state-transition matrix and
parameter sensitivities) at any time in its span, DOP853 steps with their
7th-order dense output and fixed steps with quintic Hermite interpolation.
:class:`SampledTrajectory` interpolates an ephemeris file (Lagrange).

>>> import numpy as np
>>> eph = SampledTrajectory(np.arange(12) * 60.0, np.tile(np.arange(6.0), (12, 1)))
>>> float(eph.state(90.0)[5])
5.0
"""
from __future__ import annotations

import math

import numpy as np

from .tableaux import DENSE_A, DENSE_C, DENSE_D, INTERPOLATOR_POWER, N_STAGES, Step, hermite5

__all__ = ["Trajectory", "SampledTrajectory", "UniformTrajectory"]


def sample_regular(traj, step: float):
    """(times, states) of ``traj`` on a regular grid of ``step`` from its start to its end inclusive."""
    n = int(math.floor(abs(traj.t_end - traj.t_start) / step + 1e-9))
    ts = traj.t_start + np.sign(traj.t_end - traj.t_start) * step * np.arange(n + 1)
    return ts, traj.state(ts)


class Trajectory:
    """Interpolating result of a propagation (possibly backwards in time).

    Times are seconds past the force model's epoch.  ``state(t)`` works for
    scalars and arrays; ``stm``, ``sensitivity`` when variational equations were
    integrated; ``parameter_names`` lists the sensitivity columns.
    """

    def __init__(self, rhs, steps: list[Step], method: str, epoch, parameter_names=()):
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

    def _dense(self, s: Step):
        if s.F is None:
            if s.K is None:
                s.F = "hermite"
                return s.F
            K = np.empty((N_STAGES + 4, s.y0.size))
            K[:N_STAGES + 1] = s.K
            h = s.h
            for i, (a, c) in enumerate(zip(DENSE_A, DENSE_C), start=N_STAGES + 1):
                dy = (K[:i].T @ a[:i]) * h
                K[i] = self._rhs(s.t0 + c * h, s.y0 + dy)
            F = np.empty((INTERPOLATOR_POWER, s.y0.size))
            dy = s.y1 - s.y0
            F[0] = dy
            F[1] = h * s.f0 - dy
            F[2] = 2 * dy - h * (s.f1 + s.f0)
            F[3:] = h * (DENSE_D @ K)
            s.F = F
            s.K = None          # stages no longer needed
        return s.F

    def _eval_step(self, s: Step, t):
        x = (t - s.t0) / s.h
        F = self._dense(s)
        if isinstance(F, str):
            return hermite5(s, x)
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
        is_dop = np.array([not isinstance(F, str) for F in dense], dtype=bool)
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
            out[sel] = np.array([hermite5(s, xi)[cols] for xi in (t[sel] - s.t0) / s.h])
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
        return sample_regular(self, step)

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


class UniformTrajectory:
    """A trajectory on a uniform time grid t0 + i h with position, velocity and acceleration at
    every node (a fixed-step integration, an ephemeris with accelerations): quintic Hermite
    interpolation of the position on (r, v, a) at the two nodes around t, and the velocity as
    that polynomial's derivative.  Same ``state``/``span`` interface as :class:`Trajectory`.

    ``X`` (optional, (n, 6, 6+p)): the variational block [Phi | S] at the nodes, interpolated
    linearly by ``stm`` and ``sensitivity``.  ``margin`` [s]: times this far outside the span are
    extrapolated with the first or last interval's polynomial (a light-time solution at the first
    epoch looks a millisecond before it).

    >>> t = np.arange(5) * 10.0
    >>> x = np.zeros((5, 6)); x[:, 0] = 3.0 * t; x[:, 3] = 3.0
    >>> float(UniformTrajectory(t, x, np.zeros((5, 3))).state(15.0)[0])
    45.0
    """

    def __init__(self, t, x, a, epoch=None, X=None, parameter_names=(), margin: float = 0.0):
        t = np.asarray(t, float)
        if t.size < 2 or x.shape != (t.size, 6) or a.shape != (t.size, 3):
            raise ValueError("UniformTrajectory needs times (n >= 2,), states (n, 6) and accelerations (n, 3)")
        h = (t[-1] - t[0]) / (t.size - 1)
        if not np.allclose(np.diff(t), h, rtol=0, atol=1e-6 * abs(h)):
            raise ValueError("UniformTrajectory: the times must be equally spaced")
        self.t, self.x, self.a, self.h, self.epoch = t, np.asarray(x, float), np.asarray(a, float), float(h), epoch
        self.X = X
        self.parameter_names = list(parameter_names)
        self.variational = X is not None
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self.margin = float(margin)
        self.evaluations = 0

    @property
    def span(self):
        return self.t_start, self.t_end

    def _locate(self, tq, dt=None):
        lo, hi = min(self.t_start, self.t_end), max(self.t_start, self.t_end)
        m = self.margin + 1e-9
        te = tq if dt is None else tq + dt
        if tq.size and (te.min() < lo - m or te.max() > hi + m):
            raise ValueError(f"time outside the trajectory span [{lo:.3f}, {hi:.3f}] s")
        rel = tq - self.t_start
        u = (rel if dt is None else rel + dt) / self.h
        i = np.clip(np.floor(u).astype(np.int64), 0, self.t.size - 2)
        if dt is None:
            return i, u - i
        return i, ((rel - i * self.h) + dt) / self.h      # exact on the grid: dt keeps its precision

    def state_before(self, tq, tau):
        """States at tq - tau, with tau kept apart from tq (light time: no rounding to the resolution of tq)."""
        return self.state(tq, -np.asarray(tau, float))

    def state(self, tq, dt=None):
        tq = np.asarray(tq, float)
        scalar = tq.ndim == 0
        tq = np.atleast_1d(tq)
        i, s = self._locate(tq, None if dt is None else np.broadcast_to(np.asarray(dt, float), tq.shape))
        h = self.h
        p0, p1 = self.x[i, :3], self.x[i + 1, :3]
        v0, v1 = self.x[i, 3:], self.x[i + 1, 3:]
        a0, a1 = self.a[i], self.a[i + 1]
        s = s[:, None]
        s2, s3 = s * s, s * s * s
        s4, s5 = s3 * s, s3 * s2
        H0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        H1 = s - 6 * s3 + 8 * s4 - 3 * s5
        H2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5
        H3 = 10 * s3 - 15 * s4 + 6 * s5
        H4 = -4 * s3 + 7 * s4 - 3 * s5
        H5 = 0.5 * s3 - s4 + 0.5 * s5
        dH0 = -30 * s2 + 60 * s3 - 30 * s4
        dH1 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        dH2 = s - 4.5 * s2 + 6 * s3 - 2.5 * s4
        dH3 = 30 * s2 - 60 * s3 + 30 * s4
        dH4 = -12 * s2 + 28 * s3 - 15 * s4
        dH5 = 1.5 * s2 - 4 * s3 + 2.5 * s4
        out = np.empty((tq.size, 6))
        out[:, :3] = H0 * p0 + H1 * h * v0 + H2 * h * h * a0 + H3 * p1 + H4 * h * v1 + H5 * h * h * a1
        out[:, 3:] = (dH0 * p0 + dH1 * h * v0 + dH2 * h * h * a0 + dH3 * p1 + dH4 * h * v1 + dH5 * h * h * a1) / h
        return out[0] if scalar else out

    def __call__(self, t):
        return self.state(t)

    def _block(self, tq):
        if self.X is None:
            raise ValueError("this trajectory was integrated without variational equations")
        tq = np.asarray(tq, float)
        scalar = tq.ndim == 0
        i, s = self._locate(np.atleast_1d(tq))
        out = self.X[i] + s[:, None, None] * (self.X[i + 1] - self.X[i])
        return out[0] if scalar else out

    def stm(self, t):
        return self._block(t)[..., :6]

    def sensitivity(self, t):
        return self._block(t)[..., 6:]

    def sample(self, step: float):
        """(times, states) on a regular grid from start to end inclusive."""
        return sample_regular(self, step)

    @property
    def final_state(self):
        return self.x[-1].copy()
