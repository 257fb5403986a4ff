"""The GPS fit: preprocessing, the kinematic solution, the a-priori orbit, the reduced observations
and the reduced-dynamic estimate (batch least squares, or the iterated EKF+RTS).

1. arcs of dual-frequency tracking (:func:`measurements.gnss_preprocess.find_arcs`);
2. kinematic positions, at the fit's sampling, from the raw ionosphere-free code and from the
   phase-levelled code;
3. an a-priori orbit: the epoch state, Cd and Cr fitted to the phase-levelled kinematic positions
   (as navigation fixes) with the force model without empirical accelerations;
4. the observations reduced at that orbit (:mod:`.model`), decimated to ``gnss.sampling``;
5. the reduced-dynamic fit of code and phase: epoch state, Cd, Cr, the piecewise RTN empirical
   accelerations, one float ambiguity per arc and one receiver clock per epoch (eliminated epoch by
   epoch), the receiver antenna offset when asked.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from measurements.container import Measurements, MeasurementError
from measurements.gnss_preprocess import find_arcs, smoothed_code
from models.frames import make_rotation
from models.propagation import Propagator
from od.estimation import BatchLeastSquares, Problem
from od.estimation.kinematic import kinematic_positions

from ..fitting import solve
from .model import antenna_rtn, clock_bridge, corrections, force_model, measurements_of, transmitters
from .readers import read_inputs

__all__ = ["GpsFit", "fit_gps", "prepare"]


@dataclass
class GpsFit:
    """Everything the stage reports: inputs, arcs, kinematic solutions, the problem and solution."""
    job: object
    inputs: object
    arcs: object
    kinematic_code: object
    kinematic_levelled: object
    apriori: np.ndarray
    problem: Problem
    solution: object
    seconds: dict
    links: tuple


def _rotation_for(job):
    fm = job.forces
    return lambda epoch: make_rotation(fm.get("earth_rotation", "iau2006"), epoch)


def _window(job, obs):
    """Epoch indices fitted: within ``fit.hours`` and on the ``gnss.sampling`` grid."""
    t = obs.t
    step = max(1, int(round(job.sampling / (obs.interval or float(np.median(np.diff(t)))))))
    keep = t <= job.hours * 3600.0 + 1e-6
    grid = np.zeros(t.size, bool)
    grid[::step] = True
    return np.nonzero(keep & grid)[0]


def _initial_state(kin, rot, span=240.0):
    """A GCRF state at the first valid kinematic position: a cubic through the positions of the first
    ``span`` seconds (a quadratic would leave the orbit's jerk, tens of m/s, in the velocity)."""
    ok = np.nonzero(kin.valid)[0]
    if ok.size < 5:
        raise MeasurementError("too few kinematic positions for an initial state")
    t = kin.t[ok]
    sel = ok[t <= t[0] + span]
    if sel.size < 6:
        sel = ok[:6]
    tt = kin.t[sel] - kin.t[sel[0]]
    c = [np.polyfit(tt, kin.r[sel, i], 3) for i in range(3)]
    x = np.array([np.polyval(ci, 0.0) for ci in c] + [np.polyval(np.polyder(ci), 0.0) for ci in c])
    return x, float(kin.t[sel[0]])


def _nav_fixes(kin, rot, epoch, idx, sat, sigma):
    """The kinematic positions (Earth-fixed) as navigation fixes, for the a-priori orbit."""
    ok = idx[kin.valid[idx]]
    t = kin.t[ok]
    M = np.stack([rot.matrix(float(x)) for x in t])
    r = np.einsum("nij,nj->ni", M, kin.r[ok])
    n = t.size
    return Measurements(epoch, np.repeat(t, 3), np.tile(["nav_x", "nav_y", "nav_z"], n), r.ravel(),
                        np.full(3 * n, sigma), [sat] * (3 * n), ["-"] * (3 * n))


#: the a-priori orbit grows over these spans [h], each fit starting from the one before: from a state
#: differenced out of kinematic positions, a day is beyond Gauss-Newton's reach in one step
APRIORI_SPANS_H = (1.0, 4.0, 12.0)


def _apriori_orbit(job, model0, kin, inputs, fit_idx):
    """The epoch state (with Cd and Cr) fitted to the phase-levelled kinematic positions, over arcs
    growing to the whole span; returns (state, the last fit's Solution)."""
    obs = inputs.obs
    x, t_first = _initial_state(kin, inputs.rotation)
    if t_first > 0.0:                                  # the state at t = 0: back from the first fix
        x = _propagated(model0, x, t_first, 0.0)
    nav = _nav_fixes(kin, inputs.rotation, obs.epoch, np.arange(fit_idx.size), job.sat["name"], 0.3)
    t_end = float(obs.t[fit_idx[-1]])
    sol = None
    for span in [h * 3600.0 for h in APRIORI_SPANS_H if h * 3600.0 < t_end] + [t_end]:
        pb = Problem(model0, x, _until(nav, span), sigma_x0=(1e3,) * 3 + (1.0,) * 3, t_end=span + 1.0)
        sol = BatchLeastSquares(pb, edit_sigma=5.0, max_iterations=10).solve()
        x, _ = pb.cartesian(np.asarray(sol.values))
    if not sol.converged:
        raise MeasurementError(f"{job.observations}: the a-priori orbit fitted to the kinematic positions did not "
                               f"converge ({sol.message}): the positions do not make an orbit")
    return x, sol


def _propagated(model, x, t_from, t_to):
    """``x`` at ``t_from`` carried to ``t_to`` with ``model`` (the model's clock starts at t_from)."""
    traj = Propagator(model, method="dop853").propagate(x, t_to, t_start=t_from)
    return traj.state(np.array([t_to]))[0]


def _until(m, span):
    keep = m.t <= span + 1e-6
    return Measurements(m.epoch, m.t[keep], m.kind[keep], m.value[keep], m.sigma[keep], m.sat[keep], m.other[keep])


def prepare(job, corr=None):
    """Read, preprocess, position kinematically and fit the a-priori orbit; the reduced observations."""
    sec = {}
    t0 = time.perf_counter()
    inputs = read_inputs(job, _rotation_for(job))
    sec["read"] = time.perf_counter() - t0
    obs = inputs.obs
    t0 = time.perf_counter()
    arcs = find_arcs(obs, job.codes, job.phases)
    sec["preprocess"] = time.perf_counter() - t0
    fit_idx = _window(job, obs)
    model0 = force_model(job, obs.epoch, empirical=False)
    tx = transmitters(job, inputs, model0.ephemeris, corr)
    cols = np.array([inputs.orbits.index(s) for s in obs.sats])
    body = job.sat["antenna"] if job.corrections["receiver_antenna"] else None
    t0 = time.perf_counter()
    pc = np.where(arcs.used, arcs.comb["PC"], np.nan)
    kw = dict(antenna_body=body, partner=job.sat["partner"], elevation_cutoff_deg=job.elevation_cutoff_deg)
    kin_code = kinematic_positions(tx, pc[fit_idx], obs.t[fit_idx], cols, sigma=job.code_sigma_m,
                                   elevation_weighting=True, max_sigma_3d=job.kinematic_max_sigma_m, **kw)
    kin_lev = kinematic_positions(tx, smoothed_code(arcs)[fit_idx], obs.t[fit_idx], cols, sigma=0.1, **kw)
    sec["kinematic"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    x_ap, sol0 = _apriori_orbit(job, model0, kin_lev, inputs, fit_idx)
    sec["apriori"] = time.perf_counter() - t0
    return inputs, arcs, kin_code, kin_lev, (x_ap, sol0, model0), tx, cols, fit_idx, sec


def reduced_measurements(job, inputs, arcs, tx, cols, fit_idx, traj, corr=None):
    """The fitted links' reduced code and phase (:func:`.model.measurements_of`)."""
    obs = inputs.obs
    use = arcs.used[fit_idx]
    e_loc, s = np.nonzero(use)
    e = fit_idx[e_loc]
    t = obs.t[e]
    x = traj.state(t)
    red = corrections(job, tx, t, cols[s], x[:, :3], x[:, 3:], arcs.arc[e, s], corr)
    ok = np.all(np.isfinite(np.stack(list(red.values()))), axis=0)
    if not ok.any():
        raise MeasurementError(f"{job.observations}: no observation left after the GPS clocks flagged bad")
    ok &= ~(np.degrees(red["elevation"]) < job.elevation_cutoff_deg)
    if not ok.any():
        raise MeasurementError(f"{job.observations}: no observation above the elevation cut-off "
                               f"(gnss.elevation_cutoff_deg = {job.elevation_cutoff_deg:g})")
    e, s = e[ok], s[ok]
    red = {k: v[ok] for k, v in red.items()}
    return measurements_of(job, obs, arcs, red, e, s, job.sat["name"]), (e, s, red)


def fit_gps(job, corr=None, prepared=None, say=None) -> GpsFit:
    """The whole fit of the job (``corr``: the corrections to apply instead of the job's, for the
    ablation; ``prepared``: the reading and a-priori to reuse)."""
    corr = corr or job.corrections
    inputs, arcs, kin_code, kin_lev, (x_ap, _, model0), tx, cols, fit_idx, sec = prepared or prepare(job, corr)
    sec = dict(sec)
    if prepared is not None:
        tx = transmitters(job, inputs, model0.ephemeris, corr)
    t_end = float(inputs.obs.t[fit_idx[-1]]) + 1.0
    traj0 = Propagator(model0, method="dop853").propagate(x_ap, t_end)
    t0 = time.perf_counter()
    meas, links = reduced_measurements(job, inputs, arcs, tx, cols, fit_idx, traj0, corr)
    sec["reduction"] = time.perf_counter() - t0
    # the filter's process noise stands for the empirical accelerations: it carries none of its own
    model = force_model(job, inputs.obs.epoch, like=model0, empirical=job.estimator == "batch")
    sig = (10.0,) * 3 + (0.01,) * 3
    t0 = time.perf_counter()
    problem = Problem(model, x_ap, meas, gps=inputs.orbits, sigma_x0=sig, ambiguity_sigma=100.0, t_end=t_end,
                      antenna_rtn=antenna_rtn(job, corr), antenna_sigma=0.05 if job.sat["estimate_antenna"] else None,
                      clock_bridge=clock_bridge(job, tx))
    sol = solve(problem, job, "the batch estimator (fit.estimator = \"batch\", the default) may fit these data", say)
    sec["fit"] = time.perf_counter() - t0
    return GpsFit(job, inputs, arcs, kin_code, kin_lev, x_ap, problem, sol, sec, links)
