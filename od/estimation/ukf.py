"""Unscented Kalman filter (filterpy's UnscentedKalmanFilter) on GPS navigation fixes.

The operational orbit-determination case (ODEM-style inputs): ITRF position fixes,
state = position, velocity and up to a few force parameters (the drag coefficient).
Each sigma point is propagated with the toolkit's propagator between epochs (no
linearisation of the dynamics); the measurement function is the Problem's
navigation-fix model.  White acceleration noise ``q_acc`` (state noise
compensation) keeps the filter open.  The filter has no smoother: the Solution's
values are the filtered state at its last epoch (``Solution.epoch``).

>>> # UnscentedNavigationFilter(Problem(model, x0, fixes, kinds=("nav_x", "nav_y", "nav_z"))).solve()
"""
from __future__ import annotations

import time

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from measurements.registry import NAV_KINDS
from models.propagation import Propagator, SampledTrajectory

from .ekf import FilterDiverged, PointTrajectory, filter_health
from .problem import Problem
from .solution import Solution

__all__ = ["UnscentedNavigationFilter"]


class UnscentedNavigationFilter:
    def __init__(self, problem: Problem, q_acc=1e-7, alpha=1e-3, beta=2.0, kappa=0.0):
        m = problem.measurements
        if not np.all(np.isin(m.kind, NAV_KINDS[:3])):
            raise ValueError("the UKF uses GPS navigation position fixes only (nav_x, nav_y, nav_z)")
        self.problem = problem
        self.meas = m
        self.model = problem.model
        self.params = problem.force_parameters
        if len(self.params) > 3:
            raise ValueError("the UKF carries at most a few force parameters (each adds two sigma points)")
        self.x0 = np.concatenate([problem.cartesian()[0], [p.value for p in self.params]])
        self.P0 = np.diag(np.concatenate([problem.sigma_x0 ** 2,
                                          [(p.sigma if np.isfinite(p.sigma) else 1.0) ** 2 for p in self.params]]))
        self.q_acc = q_acc
        self.points = MerweScaledSigmaPoints(len(self.x0), alpha=alpha, beta=beta, kappa=kappa)

    def _fix_rows(self, tk):
        """The rows of the epoch tk in nav_x, nav_y, nav_z order."""
        m = self.meas
        rows = np.nonzero(np.abs(m.t - tk) < 1e-6)[0]
        return np.array([next(i for i in rows if m.kind[i] == k) for k in NAV_KINDS[:3]])

    def solve(self) -> Solution:
        m = self.meas
        epochs = np.unique(np.round(m.t, 6))
        n = len(self.x0)
        clock = {"t": float(epochs[0])}
        model, pb = self.model, self.problem

        def fx(x, dt):                          # sigma point through the dynamics
            if dt <= 0:
                return x.copy()
            for j, p in enumerate(self.params):
                p.set(x[6 + j])
            t0 = clock["t"]
            traj = Propagator(model).propagate(x[:6], t0 + dt, t_start=t0)
            return np.concatenate([traj.final_state, x[6:]])

        def hx(x):                              # sigma point through the measurement model
            return pb.geometry(PointTrajectory(clock["t_meas"], x[:6]), clock["rows"])[0]

        ukf = UnscentedKalmanFilter(dim_x=n, dim_z=3, dt=1.0, hx=hx, fx=fx, points=self.points)
        ukf.x = self.x0.copy()
        ukf.P = self.P0.copy()
        states, times, nis = [], [], []
        prefit = np.full(len(m), np.nan)
        t_prev = float(epochs[0])
        t_start = time.perf_counter()
        for tk in epochs:
            dt = float(tk - t_prev)
            clock["t"] = t_prev
            q = self.q_acc ** 2
            Q = np.zeros((n, n))
            Q[:3, :3] = np.eye(3) * q * dt ** 3 / 3
            Q[:3, 3:6] = Q[3:6, :3] = np.eye(3) * q * dt ** 2 / 2
            Q[3:6, 3:6] = np.eye(3) * q * dt
            ukf.Q = Q
            ukf.predict(dt=dt)
            rows = self._fix_rows(tk)
            clock["t_meas"], clock["rows"] = float(tk), rows
            ukf.update(m.value[rows], R=np.diag(m.sigma[rows] ** 2))
            prefit[rows] = ukf.y                              # y = z - h(x_pred), before the update
            nis.append(float(ukf.y @ np.linalg.solve(ukf.S, ukf.y)) / 3.0)
            if not np.all(np.isfinite(ukf.x)):
                raise FilterDiverged(f"UKF diverged at t = {tk:.1f} s", t_prev, states[-1] if states else self.x0, None)
            states.append(ukf.x.copy())
            times.append(float(tk))
            t_prev = float(tk)
        wall = time.perf_counter() - t_start
        X = np.array(states)
        post = np.empty(len(m))
        for k, tk in enumerate(times):
            rows = self._fix_rows(tk)
            post[rows] = m.value[rows] - pb.geometry(PointTrajectory(tk, X[k, :6]), rows)[0]
        traj = SampledTrajectory(np.array(times), X[:, :6], order=min(10, len(times)))
        edited = np.zeros(len(m), bool)
        converged, message = filter_health(np.array(nis), edited)
        return Solution(estimator="ukf", epoch=times[-1], names=list(pb.names[:6]) + [p.name for p in self.params],
                        values=X[-1].copy(), apriori=self.x0.copy(), covariance=ukf.P.copy(), t=m.t.copy(),
                        kinds=m.kind.copy(), other=m.other.copy(), measurements=m, prefit=prefit, postfit=post,
                        row_sigma=m.sigma.copy(), edited=edited, iterations=[{"filter_s": wall, "epochs": len(times)}],
                        converged=converged, message=message, trajectory=traj, nis=np.array(nis),
                        epoch_times=np.array(times), epoch_states=X,
                        parameters=list(pb.state_parameters) + list(self.params))
