"""An orbit fitted to an ephemeris: the epoch state and force parameters (gravity coefficients) that
make a model's orbit follow given positions, with the compiled fixed-step integrator.

A gravity-field study fits its nominal orbit to the true ephemeris this way (GRM §3.3): the
observations are the ephemeris positions every ``observation_step`` seconds with unit weight; the
partials come from the variational equations the compiled Adams integrator carries with the orbit
(state transition matrix and parameter sensitivities).  The first iterations run on the shorter
arcs of ``arcs`` (the along-track error of an unfitted long arc is far outside the linear range),
then the whole arc, until the epoch-position correction and the residual RMS settle; each step is
the toolkit's equilibrated normal-equation solve (:func:`od.estimation.normal.solve_normal`).  A fit
that does not settle within ``max_iterations`` says so and returns its last iterate.

``EphemerisFit(EphemerisProblem(model, x0, ephemeris, duration, step, ...)).solve()`` -> Solution;
the model's estimated parameters hold the estimates afterwards.

>>> # EphemerisFit(EphemerisProblem(model, truth.state(0.0), truth, 86400.0, step=8.0, order=10)).solve()
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.elements import MIN_PERIGEE, perigee_radius
from models.parameters import Parameter
from models.propagation.fixed_abm import run_abm
from models.propagation.kernel import CompiledForces

from .normal import solve_normal
from .solution import Solution

__all__ = ["EphemerisProblem", "EphemerisFit", "POSITION_TOL", "RMS_TOL"]

POSITION_TOL = 0.01         #: m, epoch-position correction below which a whole-arc iteration has settled
RMS_TOL = 1e-3              #: relative change of the residual RMS below which it has settled
_STATE = ("x", "y", "z", "vx", "vy", "vz")


@dataclass
class EphemerisProblem:
    """The model, the a-priori epoch state, the ephemeris to fit (``state(t)`` -> GCRF states), the
    arc and the compiled integrator's settings (fixed ``step``, Adams ``order``, Encke ``reference``,
    the positions compared every ``observation_step``)."""
    model: object
    x0: np.ndarray
    ephemeris: object
    duration: float
    step: float
    order: int = 10
    reference: object = None
    observation_step: float | None = None

    @property
    def parameters(self) -> list:
        return self.model.estimated_parameters()


class EphemerisFit:
    """See the module docstring; ``arcs``: the lengths [s] of the shorter first arcs."""

    def __init__(self, problem: EphemerisProblem, arcs=(), max_iterations: int = 8, progress=None):
        if max_iterations < 1:
            raise ValueError(f"max_iterations must be at least 1, got {max_iterations}")
        self.problem = problem
        self.max_iterations = max_iterations
        self.arcs = [a for a in arcs if a < problem.duration]
        self.progress = progress

    def _schedule(self):
        return (self.arcs + [self.problem.duration] * self.max_iterations)[:self.max_iterations]

    def _pass(self, x0, arc, base):
        pb = self.problem
        stride = int(round((pb.observation_step or pb.step) / pb.step))
        n_steps = int(round(arc / pb.step))
        n_steps -= n_steps % stride
        run = run_abm(CompiledForces(pb.model, 0.0, arc), x0, 0.0, pb.step, n_steps, pb.order, reference=pb.reference,
                      params=pb.parameters, stride=stride,
                      progress=(lambda t: self.progress(base + t)) if self.progress is not None else None)
        return run, pb.ephemeris.state(run.t)[:, :3] - run.x[:, :3]

    def solve(self) -> Solution:
        pb = self.problem
        params = pb.parameters
        names = list(_STATE) + [p.name for p in params]
        x0 = np.asarray(pb.x0, float).copy()
        x_ap = x0.copy()
        p_ap = np.array([p.value for p in params])
        scale = np.concatenate([np.full(3, 1.0), np.full(3, 1e-3), np.full(len(params), 1e-9)])
        schedule = self._schedule()
        log, converged, last_rms, termination = [], False, None, ""
        growing, last_corr, reason = 0, None, ""
        for it, arc in enumerate(schedule):
            run, dr = self._pass(x0, arc, sum(schedule[:it]))
            H = run.X[:, :3, :].reshape(-1, 6 + len(params)) * scale
            y = dr.reshape(-1)
            rms = float(np.sqrt(np.mean(dr ** 2)))
            dx = solve_normal(H.T @ H, H.T @ y, names)[0] * scale
            whole = arc >= pb.duration - 1e-6
            log.append({"iteration": it + 1, "arc_days": arc / 86400.0, "rms_m": rms, "max_m": float(np.abs(dr).max()),
                        "position_correction_m": float(np.linalg.norm(dx[:3]))})
            if whole and last_rms is not None and abs(rms - last_rms) <= RMS_TOL * last_rms \
                    and np.linalg.norm(dx[:3]) < POSITION_TOL:
                converged, termination = True, "the epoch-position correction and the residual RMS settled"
                break
            corr = float(np.linalg.norm(dx[:3]))
            growing = growing + 1 if whole and last_corr is not None and corr > 1.5 * last_corr > POSITION_TOL else 0
            if growing >= 2:
                reason = (f"diverging: the epoch-position correction grew over two iterations on the whole arc "
                          f"(to {corr:.3g} m)")
                break
            last_corr = corr if whole else None
            x0 = x0 + dx[:6]
            for p, d in zip(params, dx[6:]):
                p.value = p.value + d
            last_rms = rms if whole else None
        # formal sigmas from the last normal matrix, scaled by the post-fit residual
        n_obs = 3 * len(run.t)
        _, cov_s, _ = solve_normal(H.T @ H, np.zeros(H.shape[1]), names, covariance=True)
        cov = cov_s * (rms ** 2) * n_obs / max(n_obs - H.shape[1], 1) * np.outer(scale, scale)
        perigee = perigee_radius(x0)
        if converged and perigee < MIN_PERIGEE:
            converged, reason = False, (f"the fitted epoch state is not an orbit about the Earth (perigee "
                                        f"{perigee / 1e3:.0f} km from the centre)")
        message = "" if converged else reason or (f"not settled in {len(log)} iterations (the last epoch-position "
                                                  f"correction {log[-1]['position_correction_m']:.3g} m)")
        state = [Parameter(n, v, estimated=True) for n, v in zip(_STATE, x0)]
        return Solution(estimator="ephemeris fit", epoch=0.0, names=names, parameters=state + list(params),
                        values=np.concatenate([x0, [p.value for p in params]]), apriori=np.concatenate([x_ap, p_ap]),
                        covariance=cov, t=np.repeat(run.t, 3), kinds=np.tile(np.array(["pos_x", "pos_y", "pos_z"], object),
                                                                            len(run.t)),
                        postfit=y, row_sigma=np.ones(y.size), edited=np.zeros(y.size, bool), converged=converged,
                        message=message, iterations=log, termination=termination)
