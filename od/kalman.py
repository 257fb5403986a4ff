"""Extended Kalman filter with a Rauch-Tung-Striebel smoother, for GPS code and phase.

The equations on the page, in code: filterpy's ``predict(x, P, F, Q)`` and
``update(x, P, z, R, H)`` (Joseph form) carry out the time and measurement updates;
the toolkit's propagator provides the nonlinear prediction of the orbit and the
transition matrix F between epochs (state-transition matrix and parameter
sensitivities from the variational equations).

Filter state: position and velocity, the force model's estimated parameters
(Cd, Cr, the burn dv), three RTN empirical accelerations as first-order
Gauss-Markov processes (dynamic model compensation, correlation time ``tau``),
the receiver clock (white noise: re-initialised each epoch) and one float
ambiguity per *active* phase arc: an arc's ambiguity joins the state at its
first observation and leaves after its last, so the state stays small (~30).
State noise compensation adds white acceleration noise ``q_acc`` to the orbit.

Measurement editing: an observation whose normalised innovation exceeds
``gate`` is rejected.  Divergence (non-finite state, a covariance that is not
positive definite, or a sustained NIS far above 1) stops the filter with
:class:`FilterDiverged` carrying the last good state.
"""
from __future__ import annotations

import math
import time

import numpy as np
from filterpy.kalman import predict as kf_predict
from filterpy.kalman import update as kf_update

from measurements.models import gps_range
from models.forces import EmpiricalAcceleration
from models.propagation import Propagator

from .solution import Solution


class FilterDiverged(RuntimeError):
    def __init__(self, message, t, x, P):
        super().__init__(message)
        self.t, self.x, self.P = t, x, P


class _PointTrajectory:
    """The filter's predicted state at one epoch, in the interface measurement models use."""

    def __init__(self, t, x):
        self.t, self.x = t, np.asarray(x, float)
        self.span = (t, t)

    def state(self, t):
        t = np.asarray(t, float)
        if np.any(np.abs(t - self.t) > 1e-6):
            raise ValueError("point trajectory evaluated away from its epoch")
        return np.tile(self.x, (t.size, 1)) if t.ndim else self.x.copy()


class ExtendedKalmanFilter:
    """``ExtendedKalmanFilter(model, x0, measurements, gps).run()`` -> Solution (smoothed).

    The model should contain an :class:`EmpiricalAcceleration` with one interval over the
    arc (its three terms become the Gauss-Markov DMC states) when ``sigma_dmc`` > 0.
    """

    def __init__(self, model, x0, measurements, gps, sigma_x0=(10.0, 10.0, 10.0, 0.01, 0.01, 0.01),
                 sigma_dmc=5e-9, tau=900.0, q_acc=1e-9, sigma_clock=1e3, sigma_ambiguity=10.0, gate=5.0,
                 smoother=True, satellite=None, max_nis=1e4):
        m = measurements.select(kind=["gps_code", "gps_phase"])
        if satellite is not None:
            m = m.select(sat=satellite)
        self.meas = m.sorted()
        self.model, self.gps = model, gps
        self.x0 = np.asarray(x0, float)
        self.sigma_x0 = np.asarray(sigma_x0, float)
        self.params = model.estimated_parameters()
        self.emp = next((c for c in model.components if isinstance(c, EmpiricalAcceleration)), None)
        if self.emp is not None and len(self.emp.intervals) != 1:
            raise ValueError("the EKF's empirical accelerations need one interval over the whole arc (DMC states)")
        emp_ids = {id(p) for p in self.emp.parameters} if self.emp is not None else set()
        self.is_dmc = np.array([id(p) in emp_ids for p in self.params], bool)
        self.sigma_dmc, self.tau, self.q_acc = sigma_dmc, tau, q_acc
        self.sigma_clock, self.sigma_amb, self.gate = sigma_clock, sigma_ambiguity, gate
        self.smoother, self.max_nis = smoother, max_nis
        self.n_fixed = 6 + len(self.params) + 1           # orbit, parameters, clock

    def _names(self, arcs):
        return (["x", "y", "z", "vx", "vy", "vz"] + [p.name for p in self.params] + ["clock"]
                + [f"amb[{a}]" for a in arcs])

    def run(self) -> Solution:
        m = self.meas
        epochs, first = np.unique(np.round(m.t, 6), return_index=True)
        last_of_arc = {}
        for i in np.nonzero(m.kind == "gps_phase")[0]:
            last_of_arc[int(m.arc[i])] = max(last_of_arc.get(int(m.arc[i]), -1.0), m.t[i])
        npar = len(self.params)
        # initial state and covariance
        x = np.concatenate([self.x0, [p.value for p in self.params], [0.0]])
        P = np.diag(np.concatenate([self.sigma_x0 ** 2,
                                    [self.sigma_dmc ** 2 if d else (p.sigma ** 2 if np.isfinite(p.sigma) else 1e6 * p.scale ** 2)
                                     for p, d in zip(self.params, self.is_dmc)],
                                    [self.sigma_clock ** 2]]))
        arcs: list[int] = []
        history = []
        t_prev = float(epochs[0])
        nis_log = []
        residual_rows = np.full(len(m), np.nan)
        innov_norm = np.full(len(m), np.nan)
        edited = np.zeros(len(m), bool)
        t_start = time.perf_counter()
        for k, tk in enumerate(epochs):
            rows = np.nonzero(np.abs(m.t - tk) < 1e-6)[0]
            # ---------------- time update: propagate orbit and parameters, assemble F (rectangular when
            # arcs leave or join) and Q
            new_arcs = [int(a) for a in dict.fromkeys(m.arc[rows][m.kind[rows] == "gps_phase"]) if int(a) not in arcs]
            keep = [a for a in arcs if last_of_arc[a] >= tk - 1e-6]
            n_old, n_new = len(x), self.n_fixed + len(keep) + len(new_arcs)
            F = np.zeros((n_new, n_old))
            Q = np.zeros((n_new, n_new))
            x_new = np.zeros(n_new)
            dt = float(tk - t_prev)
            if dt > 0:
                for j, p in enumerate(self.params):
                    p.set(x[6 + j])
                traj = Propagator(self.model, events=False).propagate(x[:6], tk, t_start=t_prev, variational=True)
                phi = traj.stm(tk)
                S = traj.sensitivity(tk)
                x_new[:6] = traj.final_state
            else:
                phi, S = np.eye(6), np.zeros((6, npar))
                x_new[:6] = x[:6]
            F[:6, :6] = phi
            F[:6, 6:6 + npar] = S
            decay = math.exp(-dt / self.tau) if self.tau > 0 else 1.0
            for j in range(npar):
                F[6 + j, 6 + j] = decay if self.is_dmc[j] else 1.0
                x_new[6 + j] = x[6 + j] * F[6 + j, 6 + j]
                if self.is_dmc[j]:
                    Q[6 + j, 6 + j] = self.sigma_dmc ** 2 * (1 - decay ** 2)
            # white-noise acceleration on the orbit (state noise compensation)
            q = self.q_acc ** 2
            Q[:3, :3] += np.eye(3) * q * dt ** 3 / 3
            Q[:3, 3:6] += np.eye(3) * q * dt ** 2 / 2
            Q[3:6, :3] += np.eye(3) * q * dt ** 2 / 2
            Q[3:6, 3:6] += np.eye(3) * q * dt
            c = 6 + npar
            Q[c, c] = self.sigma_clock ** 2                  # clock: white noise, F row zero
            for i, a in enumerate(keep):
                F[self.n_fixed + i, self.n_fixed + arcs.index(a)] = 1.0
                x_new[self.n_fixed + i] = x[self.n_fixed + arcs.index(a)]
            for i, a in enumerate(new_arcs):
                j = self.n_fixed + len(keep) + i
                Q[j, j] = self.sigma_amb ** 2
                x_new[j] = self._initial_ambiguity(rows, a)
            P_pred = F @ P @ F.T + Q
            x_pred = x_new
            arcs = keep + new_arcs
            # ---------------- measurement update
            idx = np.array([self.gps.index(s) for s in m.other[rows]])
            g = gps_range(_PointTrajectory(tk, x_pred[:6]), self.gps, np.full(rows.size, tk), idx)
            H = np.zeros((rows.size, n_new))
            H[:, :6] = g["H"]
            H[:, c] = 1.0
            hx = g["rho"] + x_pred[c]
            ph = m.kind[rows] == "gps_phase"
            for r_i in np.nonzero(ph)[0]:
                j = self.n_fixed + arcs.index(int(m.arc[rows[r_i]]))
                H[r_i, j] = 1.0
                hx[r_i] += x_pred[j]
            y = m.value[rows] - hx
            R = np.diag(m.sigma[rows] ** 2)
            Sinn = H @ P_pred @ H.T + R
            z_norm = np.abs(y) / np.sqrt(np.diag(Sinn))
            ok = z_norm < self.gate if k > 0 else np.ones(rows.size, bool)
            edited[rows[~ok]] = True
            innov_norm[rows] = z_norm
            if ok.any():
                Hs, ys, Rs = H[ok], y[ok], R[np.ix_(ok, ok)]
                # filterpy's linear update applied to the linearised measurement: z' = y + H x_pred
                x_post, P_post = kf_update(x_pred.copy(), P_pred.copy(), ys + Hs @ x_pred, Rs, Hs)
                Sk = Hs @ P_pred @ Hs.T + Rs
                nis = float(ys @ np.linalg.solve(Sk, ys)) / ok.sum()
            else:
                x_post, P_post, nis = x_pred.copy(), P_pred.copy(), float("nan")
            nis_log.append(nis)
            if not np.all(np.isfinite(x_post)) or not np.all(np.isfinite(P_post)) or \
                    (len(nis_log) > 10 and np.nanmedian(nis_log[-10:]) > self.max_nis):
                raise FilterDiverged(f"EKF diverged at t = {tk:.1f} s (median NIS of the last 10 epochs "
                                     f"{np.nanmedian(nis_log[-10:]):.1e}); last good state returned", t_prev,
                                     history[-1]["x_post"] if history else self.x0, history[-1]["P_post"] if history else None)
            P_post = 0.5 * (P_post + P_post.T)
            history.append({"t": float(tk), "F": F, "Q": Q, "x_pred": x_pred, "P_pred": P_pred, "x_post": x_post,
                            "P_post": P_post, "arcs": list(arcs), "rows": rows})
            x, P, t_prev = x_post, P_post, float(tk)
        filter_time = time.perf_counter() - t_start
        smoothed = self._rts(history) if self.smoother else [(h["x_post"], h["P_post"]) for h in history]
        # residuals with the smoothed (or filtered) estimates
        post = np.full(len(m), np.nan)
        states = np.array([s[0][:6] for s in smoothed])
        for h, (xs, _) in zip(history, smoothed):
            rows = h["rows"]
            idx = np.array([self.gps.index(s) for s in m.other[rows]])
            g = gps_range(_PointTrajectory(h["t"], xs[:6]), self.gps, np.full(rows.size, h["t"]), idx)
            hx = g["rho"] + xs[6 + npar]
            for r_i in np.nonzero(m.kind[rows] == "gps_phase")[0]:
                hx[r_i] += xs[self.n_fixed + h["arcs"].index(int(m.arc[rows[r_i]]))]
            post[rows] = m.value[rows] - hx
        from models.propagation import SampledTrajectory
        traj = SampledTrajectory(np.array([h["t"] for h in history]), states, order=min(10, len(history)))
        x0s, P0s = smoothed[0]
        names = self._names(history[0]["arcs"])
        n0 = 6 + npar
        return Solution(names[:n0], x0s[:n0].copy(), np.concatenate([self.x0, [p.reference for p in self.params]]),
                        P0s[:n0, :n0].copy(), np.arange(len(m)), m.kind.copy(), innov_norm * m.sigma, post,
                        m.sigma.copy(), edited, [{"filter_s": filter_time, "epochs": len(history)}], True,
                        "", "ekf+rts" if self.smoother else "ekf", traj,
                        extra={"t": m.t.copy(), "nis": np.array(nis_log), "measurements": m,
                               "epoch_states": states, "epoch_times": np.array([h["t"] for h in history]),
                               "final_parameters": dict(zip([p.name for p in self.params],
                                                            smoothed[-1][0][6:6 + npar]))})

    def _initial_ambiguity(self, rows, arc):
        m = self.meas
        ph = [i for i in rows if m.kind[i] == "gps_phase" and int(m.arc[i]) == arc]
        code = [i for i in rows if m.kind[i] == "gps_code" and m.other[i] == m.other[ph[0]]]
        return float(m.value[ph[0]] - m.value[code[0]]) if code else 0.0

    @staticmethod
    def _rts(history):
        """Rauch-Tung-Striebel: C_k = P_k F^T P_pred^-1, x_s = x + C (x_s' - x_pred'), P_s = P + C (P_s' - P_pred') C^T.

        F may be rectangular (ambiguity states leave and join between epochs)."""
        n = len(history)
        out = [None] * n
        out[-1] = (history[-1]["x_post"], history[-1]["P_post"])
        for k in range(n - 2, -1, -1):
            h, h1 = history[k], history[k + 1]
            F = h1["F"]
            C = h["P_post"] @ F.T @ np.linalg.inv(h1["P_pred"])
            xs1, Ps1 = out[k + 1]
            xs = h["x_post"] + C @ (xs1 - h1["x_pred"])
            Ps = h["P_post"] + C @ (Ps1 - h1["P_pred"]) @ C.T
            out[k] = (xs, 0.5 * (Ps + Ps.T))
        return out
