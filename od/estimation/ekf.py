"""Extended Kalman filter with a Rauch-Tung-Striebel smoother, for GPS code and phase and laser ranges.

filterpy's ``predict(x, P, F, Q)`` and ``update(x, P, z, R, H)`` (Joseph form)
carry out the time and measurement updates; the toolkit's propagator provides the
nonlinear prediction of the orbit and the transition matrix F between epochs
(state-transition matrix and parameter sensitivities from the variational
equations); the Problem's measurement models give h(x) and H.

Filter state: position and velocity, the force model's estimated parameters
(Cd, Cr, the burn dv), three RTN empirical accelerations as first-order
Gauss-Markov processes (dynamic model compensation, correlation time ``tau``),
the estimated laser range biases (per station or per pass, constant), the
receiver clock (white noise: re-initialised each epoch; it enters the GNSS rows
only) and one float
ambiguity per *active* phase arc: an arc's ambiguity joins the state at its
first observation and leaves after its last, so the state stays small (~30).
State noise compensation adds white acceleration noise ``q_acc`` to the orbit.

A parameter leaving its bounds after an update (Cr below zero) is put back on
the bound.  ``hold_parameters`` starts the force parameters and biases with a
negligible sigma, so the filter fits the orbit alone: the first pass of an
iterated filter-smoother whose a-priori orbit is too poor for the parameters
to be linearised about it (see ``od fit``).

Measurement editing: per epoch, the row whose standardised post-update residual
exceeds ``gate`` most is rejected and the update repeated (the epoch's rows
determine its clock, so one gross error among ten clean ranges stands out).
Divergence (a non-finite state or covariance, or a sustained NIS far above 1)
stops the filter: the Solution then holds the epochs processed, ``converged`` is
False and ``message`` says where and why.  A filter that ran to the end but is
inconsistent (median NIS outside its band, many rows edited) is not converged
either (:func:`filter_health`).

>>> # ExtendedKalmanFilter(Problem(model, x0, measurements, gps=gps, kinds=("gps_code", "gps_phase"))).solve()
"""
from __future__ import annotations

import math
import time

import numpy as np
from filterpy.kalman import update as kf_update

from measurements.modifiers import ReceiverClock
from models.constants import GM_EARTH_IERS
from models.forces import EmpiricalAcceleration
from models.propagation import Propagator, SampledTrajectory

from .problem import Problem
from .solution import MAX_EDITED_FRACTION, NIS_BAND, Solution

__all__ = ["ExtendedKalmanFilter", "FilterDiverged", "PointTrajectory", "filter_health"]


class FilterDiverged(RuntimeError):
    def __init__(self, message, t, x, P):
        super().__init__(message)
        self.t, self.x, self.P = t, x, P


class PointTrajectory:
    """A filter's state at one epoch, in the interface measurement models use.  Within a second of
    the epoch (light times of ranges) the state moves by a second-order two-body Taylor step: a few
    micrometres off for 0.1 s at a LAGEOS orbit, none at the epoch itself."""

    MAX_DT = 1.0
    GM = GM_EARTH_IERS

    def __init__(self, t, x):
        self.t, self.x = t, np.asarray(x, float)
        self.span = (t, t)

    def state(self, t):
        t = np.asarray(t, float)
        dt = t - self.t
        if np.any(np.abs(dt) > self.MAX_DT):
            raise ValueError("point trajectory evaluated more than a second from its epoch")
        if not np.any(dt):
            return np.tile(self.x, (t.size, 1)) if t.ndim else self.x.copy()
        r, v = self.x[:3], self.x[3:]
        a = -self.GM * r / np.linalg.norm(r) ** 3
        d = np.atleast_1d(dt)[:, None]
        out = np.hstack([r + v * d + 0.5 * a * d * d, v + a * d])
        return out if t.ndim else out[0]


def filter_health(nis, edited, stopped=""):
    """(converged, message) of a filter run: no divergence stop, median NIS per row inside
    :data:`NIS_BAND`, fewer than :data:`MAX_EDITED_FRACTION` of the rows edited."""
    if stopped:
        return False, stopped
    med = float(np.nanmedian(nis)) if np.any(np.isfinite(nis)) else float("nan")
    frac = float(np.mean(edited)) if len(edited) else 0.0
    problems = []
    if not (NIS_BAND[0] <= med <= NIS_BAND[1]):
        problems.append(f"median NIS per row {med:.3g} outside [{NIS_BAND[0]}, {NIS_BAND[1]}]")
    if frac > MAX_EDITED_FRACTION:
        problems.append(f"{100 * frac:.1f} % of the rows edited")
    return (not problems), "; ".join(problems)


class ExtendedKalmanFilter:
    """``ExtendedKalmanFilter(problem, ...).solve()`` -> Solution (smoothed with ``smoother=True``).

    The problem's a-priori state sigmas and ambiguity sigma start the filter.  The model should
    contain an :class:`EmpiricalAcceleration` with one interval over the arc (its three terms
    become the Gauss-Markov DMC states) when ``sigma_dmc`` > 0.
    """

    def __init__(self, problem: Problem, sigma_dmc=5e-9, tau=900.0, q_acc=1e-9, sigma_clock=1e3, gate=5.0,
                 smoother=True, max_nis=1e4, hold_parameters=False):
        if problem.state != "cartesian":
            raise ValueError("the EKF needs a Cartesian epoch state")
        self.problem = problem
        self.meas = problem.measurements
        self.model = problem.model
        self.x0 = problem.cartesian()[0]
        self.sigma_x0 = problem.sigma_x0
        self.force = problem.force_parameters
        self.bias_mods = problem.bias_modifiers        # constant range biases: states like the force parameters
        self.biases = problem.families["bias"]
        self.params = self.force + self.biases
        self._index = {p: 6 + j for j, p in enumerate(self.params)}     # parameter -> state index
        self.emp = problem.model.component(EmpiricalAcceleration)
        if self.emp is not None and len(self.emp.intervals) != 1:
            raise ValueError("the EKF's empirical accelerations need one interval over the whole arc (DMC states)")
        dmc = set(self.emp.parameters) if self.emp is not None else set()
        self.is_dmc = np.array([p in dmc for p in self.params], bool)
        self.sigma_dmc, self.tau, self.q_acc = sigma_dmc, tau, q_acc
        self.sigma_clock, self.sigma_amb, self.gate = sigma_clock, problem.ambiguity_sigma, gate
        self.smoother, self.max_nis = smoother, max_nis
        self.hold = hold_parameters      # force parameters and biases held at their values (orbit only)
        self.n_fixed = 6 + len(self.params) + 1           # orbit, parameters, clock

    def _names(self, arcs):
        return (["x", "y", "z", "vx", "vy", "vz"] + [p.name for p in self.params] + ["clock"]
                + [f"amb[{a}]" for a in arcs])

    # ------------------------------------------------------------ time update
    def _time_update(self, x, P, arcs, t_prev, tk, rows, last_of_arc):
        """x_pred = f(x), P_pred = F P F^T + Q with F rectangular where ambiguity states leave or join."""
        m, npar = self.meas, len(self.params)
        new_arcs = [int(a) for a in dict.fromkeys(m.arc[rows][m.kind[rows] == "gps_phase"]) if int(a) not in arcs]
        keep = [a for a in arcs if last_of_arc[a] >= tk - 1e-6]
        n_new = self.n_fixed + len(keep) + len(new_arcs)
        F = np.zeros((n_new, len(x)))
        Q = np.zeros((n_new, n_new))
        x_new = np.zeros(n_new)
        dt = float(tk - t_prev)
        if dt > 0:
            for j, p in enumerate(self.force):
                p.set(x[6 + j])
            # shadow events located: across a shadow boundary the step control alone leaves
            # decimetres over a day on a laser satellite
            traj = Propagator(self.model).propagate(x[:6], tk, t_start=t_prev, variational=True)
            phi, S = traj.stm(tk), traj.sensitivity(tk)
            x_new[:6] = traj.final_state
        else:
            phi, S = np.eye(6), np.zeros((6, len(self.force)))
            x_new[:6] = x[:6]
        F[:6, :6] = phi
        F[:6, 6:6 + len(self.force)] = S
        decay = math.exp(-dt / self.tau) if self.tau > 0 else 1.0
        for j in range(npar):
            F[6 + j, 6 + j] = decay if self.is_dmc[j] else 1.0
            x_new[6 + j] = x[6 + j] * F[6 + j, 6 + j]
            if self.is_dmc[j]:
                Q[6 + j, 6 + j] = self.sigma_dmc ** 2 * (1 - decay ** 2)     # Gauss-Markov driving noise
        # white-noise acceleration on the orbit (state noise compensation)
        q = self.q_acc ** 2
        Q[:3, :3] += np.eye(3) * q * dt ** 3 / 3
        Q[:3, 3:6] += np.eye(3) * q * dt ** 2 / 2
        Q[3:6, :3] += np.eye(3) * q * dt ** 2 / 2
        Q[3:6, 3:6] += np.eye(3) * q * dt
        c = 6 + npar
        Q[c, c] = self.sigma_clock ** 2                    # clock: white noise, F row zero
        for i, a in enumerate(keep):
            F[self.n_fixed + i, self.n_fixed + arcs.index(a)] = 1.0
            x_new[self.n_fixed + i] = x[self.n_fixed + arcs.index(a)]
        start = self.problem.phase_minus_code(rows) if new_arcs else {}
        for i, a in enumerate(new_arcs):
            j = self.n_fixed + len(keep) + i
            Q[j, j] = self.sigma_amb ** 2
            x_new[j] = start.get(a, 0.0)
        P_pred = F @ P @ F.T + Q
        return x_new, P_pred, F, Q, keep + new_arcs

    # ------------------------------------------------------------ measurement model
    def _h(self, tk, x, arcs, rows):
        """h(x) and H for the rows of one epoch: geometry + clock (+ the arc's ambiguity for phase)."""
        m = self.meas
        for j, p in enumerate(self.biases):
            p.value = float(x[6 + len(self.force) + j])
        rho, Hs, cols = self.problem.geometry(PointTrajectory(tk, x[:6]), rows, carried=self.bias_mods)
        H = np.zeros((rows.size, x.size))
        H[:, :6] = Hs
        for j, p, d in cols:
            H[j, self._index[p]] += d
        c = 6 + len(self.params)
        gps = np.isin(m.kind[rows], ReceiverClock.kinds)    # the receiver clock enters GNSS rows only
        H[gps, c] = 1.0
        hx = rho + np.where(gps, x[c], 0.0)
        for r_i in np.nonzero(m.kind[rows] == "gps_phase")[0]:
            j = self.n_fixed + arcs.index(int(m.arc[rows[r_i]]))
            H[r_i, j] = 1.0
            hx[r_i] += x[j]
        return hx, H

    def _measurement_update(self, k, tk, x_pred, P_pred, arcs, rows):
        """y = z - h(x_pred), S = H P H^T + R; filterpy's update; then the standardised post-update
        residuals w = r / sqrt(diag(R - H P_post H^T)) of the epoch: the worst row beyond ``gate`` is
        rejected and the update repeated.  The epoch's own rows determine its clock, so a gross error
        among them stands out even though the clock's a-priori sigma is a kilometre."""
        m = self.meas
        hx, H = self._h(tk, x_pred, arcs, rows)
        y = m.value[rows] - hx                                   # y = z - h(x)
        R = np.diag(m.sigma[rows] ** 2)
        ok = np.ones(rows.size, bool)
        while True:
            Hs, ys, Rs = H[ok], y[ok], R[np.ix_(ok, ok)]
            S = Hs @ P_pred @ Hs.T + Rs                          # S = H P H' + R
            # filterpy's linear update applied to the linearised measurement: z' = y + H x_pred
            x_post, P_post = kf_update(x_pred.copy(), P_pred.copy(), ys + Hs @ x_pred, Rs, Hs)
            r = y - H @ (x_post - x_pred)                        # post-update residuals of every row
            hph = np.sum((H @ P_post) * H, axis=1)             # diag(H P H')
            var = np.where(ok, np.diag(R) - hph, np.diag(R) + hph)
            # a row the update fits almost exactly (a new arc's first phase: leverage ~ 1) has no
            # redundancy and cannot be tested
            testable = var > 0.01 * np.diag(R)
            w = np.where(testable, np.abs(r) / np.sqrt(np.where(testable, var, 1.0)), 0.0)
            candidates = np.where(ok, w, -np.inf)
            worst = int(np.argmax(candidates))
            if ok.sum() <= 4 or candidates[worst] <= self.gate:
                break
            ok[worst] = False
        nis = float(ys @ np.linalg.solve(S, ys)) / ok.sum()     # NIS = y' S^-1 y per row
        return x_post, 0.5 * (P_post + P_post.T), y, ~ok, nis

    # ------------------------------------------------------------ run
    def _initial(self):
        x = np.concatenate([self.x0, [p.value for p in self.params], [0.0]])
        sig_p = [self.sigma_dmc if d else (p.sigma if np.isfinite(p.sigma) else 1e3 * p.scale)
                 for p, d in zip(self.params, self.is_dmc)]
        if self.hold:      # a small sigma, not zero: the smoother inverts the predicted covariance
            sig_p = [1e-4 * p.scale for p in self.params]
        P = np.diag(np.concatenate([self.sigma_x0 ** 2, np.square(sig_p), [self.sigma_clock ** 2]]))
        return x, P

    def solve(self) -> Solution:
        m = self.meas
        epochs = np.unique(np.round(m.t, 6))
        last_of_arc = {}
        for i in np.nonzero(m.kind == "gps_phase")[0]:
            last_of_arc[int(m.arc[i])] = max(last_of_arc.get(int(m.arc[i]), -1.0), m.t[i])
        x, P = self._initial()
        stopped = ""
        arcs: list[int] = []
        history, nis_log = [], []
        prefit = np.full(len(m), np.nan)
        edited = np.zeros(len(m), bool)
        t_prev = 0.0                       # x0 is the state at the problem epoch
        t_start = time.perf_counter()
        for k, tk in enumerate(epochs):
            rows = np.nonzero(np.abs(m.t - tk) < 1e-6)[0]
            x_pred, P_pred, F, Q, arcs = self._time_update(x, P, arcs, t_prev, tk, rows, last_of_arc)
            x_post, P_post, y, rejected, nis = self._measurement_update(k, tk, x_pred, P_pred, arcs, rows)
            for j, p in enumerate(self.params):      # a parameter stays within its bounds (Cr >= 0)
                x_post[6 + j] = min(max(x_post[6 + j], p.minimum), p.maximum)
            prefit[rows] = y
            edited[rows[rejected]] = True
            nis_log.append(nis)
            stopped = self._diverged(x_post, P_post, nis_log, tk)
            if stopped:
                break
            history.append({"t": float(tk), "F": F, "Q": Q, "x_pred": x_pred, "P_pred": P_pred, "x_post": x_post,
                            "P_post": P_post, "arcs": list(arcs), "rows": rows})
            x, P, t_prev = x_post, P_post, float(tk)
        filter_time = time.perf_counter() - t_start
        if not history:
            raise FilterDiverged(stopped or "EKF: no epoch could be processed", float(epochs[0]), self.x0, None)
        smoothed = self._rts(history) if self.smoother else [(h["x_post"], h["P_post"]) for h in history]
        return self._solution(history, smoothed, prefit, edited, np.array(nis_log), filter_time, stopped)

    def _diverged(self, x_post, P_post, nis_log, tk):
        """Why the filter must stop at tk ("" if it need not): a non-finite state or covariance, or a
        median NIS of the last ten epochs above ``max_nis``."""
        if not (np.all(np.isfinite(x_post)) and np.all(np.isfinite(P_post))):
            return f"EKF diverged at t = {tk:.1f} s (non-finite state or covariance); the epochs before are kept"
        if len(nis_log) > 10 and np.nanmedian(nis_log[-10:]) > self.max_nis:
            return (f"EKF diverged at t = {tk:.1f} s (median NIS of the last 10 epochs "
                    f"{np.nanmedian(nis_log[-10:]):.1e}); the epochs before are kept")
        return ""

    def _solution(self, history, smoothed, prefit, edited, nis, filter_time, stopped=""):
        """Post-fit residuals with the smoothed (or filtered) states, and the Solution at the first epoch."""
        m, npar = self.meas, len(self.params)
        post = np.full(len(m), np.nan)
        for h, (xs, _) in zip(history, smoothed):
            hx, _ = self._h(h["t"], xs, h["arcs"], h["rows"])
            post[h["rows"]] = m.value[h["rows"]] - hx
        times = np.array([h["t"] for h in history])
        states = np.array([s[0][:6] for s in smoothed])
        traj = SampledTrajectory(times, states, order=min(10, len(history)))
        x0s, P0s = smoothed[0]
        n0 = 6 + npar
        processed = np.isfinite(prefit)
        converged, message = filter_health(nis[:len(history)], edited[processed], stopped)
        edited = edited | ~processed                    # rows after a divergence stop were not used
        return Solution(estimator="ekf+rts" if self.smoother else "ekf", epoch=float(times[0]),
                        names=self._names(history[0]["arcs"])[:n0], values=x0s[:n0].copy(),
                        apriori=np.concatenate([self.x0, [p.reference for p in self.params]]),
                        covariance=P0s[:n0, :n0].copy(), t=m.t.copy(), kinds=m.kind.copy(), other=m.other.copy(),
                        measurements=m, prefit=prefit, postfit=post, row_sigma=m.sigma.copy(), edited=edited,
                        iterations=[{"filter_s": filter_time, "epochs": len(history)}], converged=converged,
                        message=message, trajectory=traj, nis=nis, epoch_times=times, epoch_states=states,
                        final_values=smoothed[-1][0][:n0].copy(),
                        parameters=list(self.problem.state_parameters) + list(self.params))

    @staticmethod
    def _rts(history):
        """Rauch-Tung-Striebel, backwards over the epochs (F may be rectangular: ambiguity states leave
        and join between epochs):

        C_k = P_k F^T P_pred^-1,  x_s = x + C (x_s' - x_pred'),  P_s = P + C (P_s' - P_pred') C^T."""
        n = len(history)
        out = [None] * n
        out[-1] = (history[-1]["x_post"], history[-1]["P_post"])
        for k in range(n - 2, -1, -1):
            h, h1 = history[k], history[k + 1]
            F = h1["F"]
            try:
                C = np.linalg.solve(h1["P_pred"], F @ h["P_post"]).T     # P F' P_pred^-1 (both symmetric)
            except np.linalg.LinAlgError:
                # a state without variance (held, or without process noise): the pseudo-inverse
                # leaves it where the filter had it
                C = (np.linalg.pinv(h1["P_pred"], hermitian=True) @ (F @ h["P_post"])).T
            xs1, Ps1 = out[k + 1]
            xs = h["x_post"] + C @ (xs1 - h1["x_pred"])
            Ps = h["P_post"] + C @ (Ps1 - h1["P_pred"]) @ C.T
            out[k] = (xs, 0.5 * (Ps + Ps.T))
        return out
