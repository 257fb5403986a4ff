"""Unscented Kalman filter (filterpy's UnscentedKalmanFilter) on GPS navigation fixes.

The operational orbit-determination case (ODEM-style inputs): ITRF position fixes,
state = position, velocity and the drag coefficient.  Each sigma point is
propagated with the toolkit's propagator between epochs (no linearisation of the
dynamics), the measurement function rotates the sigma points' positions to ITRF.
White acceleration noise ``q_acc`` (state noise compensation) keeps the filter open.
"""
from __future__ import annotations

import time

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from models.propagation import Propagator, SampledTrajectory

from .batch import NAV_KINDS
from .solution import Solution


class UnscentedNavigationFilter:
    def __init__(self, model, x0, measurements, sigma_x0=(30.0, 30.0, 30.0, 0.03, 0.03, 0.03), q_acc=1e-7,
                 alpha=1e-3, beta=2.0, kappa=0.0):
        m = measurements.select(kind=[k for k in NAV_KINDS[:3]])
        if not len(m):
            raise ValueError("the UKF uses GPS navigation position fixes (nav_x, nav_y, nav_z)")
        self.meas = m.sorted()
        self.model = model
        self.params = model.estimated_parameters()
        if len(self.params) > 3:
            raise ValueError("the UKF carries at most a few force parameters (each adds two sigma points)")
        self.x0 = np.concatenate([np.asarray(x0, float), [p.value for p in self.params]])
        self.P0 = np.diag(np.concatenate([np.asarray(sigma_x0, float) ** 2,
                                          [(p.sigma if np.isfinite(p.sigma) else 1.0) ** 2 for p in self.params]]))
        self.q_acc = q_acc
        self.points = MerweScaledSigmaPoints(len(self.x0), alpha=alpha, beta=beta, kappa=kappa)

    def run(self) -> Solution:
        m = self.meas
        epochs = np.unique(np.round(m.t, 6))
        n = len(self.x0)
        state = {"t": float(epochs[0])}
        model = self.model
        rot = model.rotation

        def fx(x, dt):
            if dt <= 0:
                return x.copy()
            for j, p in enumerate(self.params):
                p.set(x[6 + j])
            t0 = state["t"]
            traj = Propagator(model, events=False).propagate(x[:6], t0 + dt, t_start=t0)
            return np.concatenate([traj.final_state, x[6:]])

        def hx(x):
            return rot.matrix(state["t_meas"]) @ x[:3]

        ukf = UnscentedKalmanFilter(dim_x=n, dim_z=3, dt=1.0, hx=hx, fx=fx, points=self.points)
        ukf.x = self.x0.copy()
        ukf.P = self.P0.copy()
        states, times, nis = [], [], []
        t_prev = float(epochs[0])
        t_start = time.perf_counter()
        for tk in epochs:
            dt = float(tk - t_prev)
            state["t"] = t_prev
            q = self.q_acc ** 2
            Q = np.zeros((n, n))
            Q[:3, :3] = np.eye(3) * q * dt ** 3 / 3
            Q[:3, 3:6] = Q[3:6, :3] = np.eye(3) * q * dt ** 2 / 2
            Q[3:6, 3:6] = np.eye(3) * q * dt
            ukf.Q = Q
            ukf.predict(dt=dt)
            rows = np.nonzero(np.abs(m.t - tk) < 1e-6)[0]
            order = [next(i for i in rows if m.kind[i] == k) for k in NAV_KINDS[:3]]
            z = m.value[order]
            state["t_meas"] = float(tk)
            ukf.update(z, R=np.diag(m.sigma[order] ** 2))
            y = ukf.y
            nis.append(float(y @ np.linalg.solve(ukf.S, y)) / 3.0)
            if not np.all(np.isfinite(ukf.x)):
                from .kalman import FilterDiverged
                raise FilterDiverged(f"UKF diverged at t = {tk:.1f} s", t_prev, states[-1] if states else self.x0, None)
            states.append(ukf.x.copy())
            times.append(float(tk))
            t_prev = float(tk)
        wall = time.perf_counter() - t_start
        X = np.array(states)
        post = np.empty(len(m))
        for k, tk in enumerate(times):
            rows = np.nonzero(np.abs(m.t - tk) < 1e-6)[0]
            pred = rot.matrix(tk) @ X[k, :3]
            for i in rows:
                post[i] = m.value[i] - pred[NAV_KINDS.index(m.kind[i])]
        traj = SampledTrajectory(np.array(times), X[:, :6], order=min(10, len(times)))
        names = ["x", "y", "z", "vx", "vy", "vz"] + [p.name for p in self.params]
        return Solution(names, X[-1].copy(), self.x0, ukf.P.copy(), np.arange(len(m)), m.kind.copy(), post.copy(),
                        post, m.sigma.copy(), np.zeros(len(m), bool), [{"filter_s": wall, "epochs": len(times)}],
                        True, "", "ukf", traj, extra={"t": m.t.copy(), "nis": np.array(nis), "epoch_states": X,
                                                      "epoch_times": np.array(times)})
