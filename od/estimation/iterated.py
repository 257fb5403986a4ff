"""The extended Kalman filter with RTS smoother, iterated from a far a-priori: sparse tracking (a laser
pass or two a day) through a filter.

``IteratedFilterSmoother(problem, max_passes=15).solve()`` -> Solution at the problem's epoch.  Each
pass filters and smooths all the data from an epoch state, and the next pass starts from the
smoothed state of the first epoch carried back to the problem's epoch (with its covariance, through
the transition matrix), the parameters at their smoothed values.  The first passes hold the force
parameters and the biases and fit the orbit alone, until one runs healthy through all the data:
from an a-priori orbit hundreds of metres off, one laser pass a day cannot separate Cr and the
biases from the orbit errors the filter is still removing, and the linearised filter would drive
them far off.  A pass the filter stops on (divergence) still improves the epoch state from the data
before the stop.

The Solution's ``trajectory`` is the last pass's smoothed states (sampled at the measurement
epochs), the filter's own orbit; its epoch state and parameters are those carried to the epoch.

After the first healthy pass the a-priori sigmas of the epoch state shrink to ten times the
smoothed sigmas (at least ``RESTART_FLOOR``, at most the problem's): a kilometre a-priori against
centimetre ranges leaves the filter's covariance too ill-conditioned for its own updates (I - KH
cancels to 1e-13), and a smoothed orbit that fits the data no longer needs it.

The passes end when one with free parameters moves the epoch position less than ``tolerance``;
the solution is converged when, besides, that pass's filter is healthy (its NIS within the band).
A filter that diverges on every pass raises :class:`FilterDiverged` naming the pass.

>>> # IteratedFilterSmoother(Problem(model, x0, ranges, stations=st, slr_bias_sigma=1.0)).solve()
"""
from __future__ import annotations

import dataclasses

import numpy as np

from models.forces import ReentryError
from models.propagation import Propagator

from .ekf import ExtendedKalmanFilter, FilterDiverged
from .problem import Problem
from .solution import MAX_WEIGHTED_RMS, Solution, residual_verdict

__all__ = ["IteratedFilterSmoother", "RESTART_FLOOR"]

#: least restart sigmas of the epoch state [m, m/s]
RESTART_FLOOR = np.array([0.05, 0.05, 0.05, 5e-5, 5e-5, 5e-5])


class IteratedFilterSmoother:
    """See the module docstring; ``q_acc``: the filter's white-noise acceleration [m/s^2/sqrt(s)];
    ``max_weighted_rms``: settled passes whose smoothed residuals are more than this many times their
    sigmas (RMS) are not converged (None: not judged)."""

    def __init__(self, problem: Problem, max_passes: int = 15, tolerance: float = 0.01, q_acc: float = 3e-10,
                 max_weighted_rms: float | None = MAX_WEIGHTED_RMS):
        self.max_weighted_rms = max_weighted_rms
        if max_passes < 1:
            raise ValueError(f"max_passes must be at least 1, got {max_passes}")
        self.problem = problem
        self.max_passes = max_passes
        self.tol = tolerance
        self.q_acc = q_acc

    def _pass(self, k, pb, values, hold):
        """One filter-smoother pass from the problem ``pb`` (its parameters at ``values``)."""
        free = pb.force_parameters + pb.families["bias"]
        if values is not None:
            for p, v in zip(free, values):
                p.value = v
        try:
            return ExtendedKalmanFilter(pb, sigma_dmc=0.0, q_acc=self.q_acc, smoother=True,
                                        hold_parameters=hold).solve()
        except (FilterDiverged, ReentryError) as exc:
            raise FilterDiverged(f"the EKF diverged in pass {k + 1} ({exc})", getattr(exc, "t", None),
                                 getattr(exc, "x", None), getattr(exc, "P", None)) from None

    def _to_epoch(self, pb, sol):
        """(epoch state, Jacobian of (epoch state, parameters) w.r.t. the smoothed first-epoch ones)."""
        nf = len(pb.force_parameters)
        if float(sol.epoch) == 0.0:
            return np.asarray(sol.values[:6], float).copy(), np.eye(len(sol.values))
        back = Propagator(pb.model).propagate(np.asarray(sol.values[:6]), 0.0, t_start=float(sol.epoch),
                                              variational=True)
        J = np.eye(len(sol.values))
        J[:6, :6] = back.stm(0.0)
        J[:6, 6:6 + nf] = back.sensitivity(0.0)
        return back.final_state, J

    def solve(self) -> Solution:
        x = self.problem.cartesian()[0]
        sigma = np.asarray(self.problem.sigma_x0, float)
        sigma0 = sigma.copy()
        values, passes, hold, last = None, [], True, None
        for k in range(self.max_passes):
            pb = self.problem if k == 0 else self.problem.with_measurements(start=x, sigma_x0=sigma)
            sol = self._pass(k, pb, values, hold)
            values = [float(v) for v in sol.values[6:]]
            for p, v in zip(pb.force_parameters, values):
                p.value = v
            x_new, J = self._to_epoch(pb, sol)
            moved = float(np.linalg.norm(x_new[:3] - x[:3]))
            keep = ~np.asarray(sol.edited, bool)
            passes.append({"pass": k + 1, "parameters_held": hold, "apriori_sigma_position_m": float(sigma[0]),
                           "epoch_position_change_m": moved,
                           "prefit_rms_m": float(np.sqrt(np.nanmean(sol.prefit[keep] ** 2))),
                           "smoothed_rms_m": float(np.sqrt(np.nanmean(sol.postfit[keep] ** 2))), "message": sol.message})
            values_epoch = np.concatenate([x_new, values])
            last = dataclasses.replace(sol, estimator="iterated ekf+rts", values=values_epoch,
                                       covariance=J @ np.asarray(sol.covariance) @ J.T, epoch=0.0,
                                       cartesian_state=x_new.copy(),
                                       cartesian_covariance=(J @ np.asarray(sol.covariance) @ J.T)[:6, :6],
                                       iterations=list(passes))
            x = x_new
            if not hold and moved < self.tol:
                # converged passes; ``converged`` stays the filter's health, and the smoothed residuals
                # must be near their sigmas
                done = dataclasses.replace(last, termination=f"the epoch position moved {moved:.3g} m in the last pass")
                z = np.asarray(sol.postfit)[keep] / np.asarray(sol.row_sigma)[keep]
                verdict = residual_verdict(float(np.sqrt(np.mean(z ** 2))) if z.size else np.nan, self.max_weighted_rms,
                                           "the passes settled") if done.converged else ""
                return dataclasses.replace(done, converged=False, message=verdict) if verdict else done
            if hold and sol.converged:
                smoothed = np.sqrt(np.clip(np.diag(last.covariance)[:6], 0.0, None))
                sigma = np.minimum(np.maximum(10.0 * smoothed, RESTART_FLOOR), sigma0)
                hold = False
        return dataclasses.replace(last, converged=False, message=(
            f"EKF+RTS not converged in {len(passes)} passes (the last moved the epoch position "
            f"{passes[-1]['epoch_position_change_m']:.3f} m; {passes[-1]['message'] or 'filter healthy'})"))
