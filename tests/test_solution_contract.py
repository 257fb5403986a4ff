"""The Solution contract, over every estimator (one table, the same two lines for each): the same fields with the same meaning, shapes and
signs, and a ``converged`` that is computed (a crippled run of the same estimator reports False)."""
import dataclasses

import numpy as np
import pytest

from conftest import GM, grace_like_model
from measurements.gps import almanac_constellation
from measurements.simulator import simulate
from models.elements import kepler_to_cartesian
from models.forces import EmpiricalAcceleration
from models.propagation import Propagator
from od.estimation import (BatchLeastSquares, ExtendedKalmanFilter, IteratedFilterSmoother, Problem, RobustSmoother,
                           SequentialLeastSquares, SGP4Fit, Solution, UnscentedNavigationFilter)

T = 1800.0
X0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)
ERR = np.array([15.0, -10.0, 8.0, 0.01, -0.01, 0.005])
GPS_KINDS = ("gps_code", "gps_phase")


def _estimation_model(dmc=False):
    m = grace_like_model(degree=20, burns=False, empirical=False, estimate=False)
    cd = next(p for p in m.parameters() if p.name == "drag.Cd")
    cd.value, cd.estimated, cd.sigma = 2.0, True, 1.0
    if dmc:
        m.components.append(EmpiricalAcceleration([(0.0, T + 1.0)], estimated=True, sigma=5e-9))
    return m


@pytest.fixture(scope="module")
def data():
    truth_model = grace_like_model(degree=20, burns=False, empirical=False, estimate=False)
    truth = Propagator(truth_model).propagate(X0, T)
    gps_meas, _ = simulate({"S": truth}, truth_model.rotation, {"slr": {"enabled": False}}, seed=41)
    nav, _ = simulate({"S": truth}, truth_model.rotation, {"gps": {"enabled": False}, "slr": {"enabled": False},
                                                           "gps_nav": {"enabled": True, "sigma_position": 1.0}}, seed=42)
    # one code row 3 m high: its post-fit residual must come out positive (observed minus computed)
    row = int(np.nonzero(gps_meas.kind == "gps_code")[0][40])
    gps_meas.value[row] += 3.0
    return truth, truth_model, gps_meas, nav, row


def _problem(data, dmc=False, **kw):
    truth, truth_model, meas, _, _ = data
    model = _estimation_model(dmc)
    return Problem(model, X0 + ERR, meas, gps=almanac_constellation(model.rotation), kinds=GPS_KINDS, **kw)


def _nav_problem(data, **kw):
    return Problem(_estimation_model(), X0 + ERR, data[3], sigma_x0=(30.0, 30.0, 30.0, 0.03, 0.03, 0.03), **kw)


#: the problem each estimator is given: GPS code and phase, the same with a DMC process, or navigation fixes
PROBLEMS = {"gps": lambda data: _problem(data),
            "gps-dmc": lambda data: _problem(data, dmc=True, sigma_x0=(30.0, 30.0, 30.0, 0.03, 0.03, 0.03),
                                              ambiguity_sigma=10.0),
            "nav": _nav_problem,
            "nav-far": lambda data: Problem(_estimation_model(), X0 + ERR, data[3])}
#: name: (problem, estimator, its options, the options that cripple it, factor the data's sigmas are cut by
#: to cripple it).  A crippled run must say it did not converge.
ESTIMATOR_TABLE = {
    "batch": ("gps", BatchLeastSquares, {}, {"max_iterations": 1}, 1.0),
    "sequential": ("gps", SequentialLeastSquares, {"update_interval": 900.0},
                   {"update_interval": 900.0, "max_iterations": 1}, 1.0),
    "ekf+rts": ("gps-dmc", ExtendedKalmanFilter, {"gate": 1e9, "max_nis": 1e12},
                {"gate": 1e9, "max_nis": 1e12}, 100.0),
    "ekf": ("gps-dmc", ExtendedKalmanFilter, {"smoother": False, "gate": 1e9, "max_nis": 1e12},
            {"smoother": False, "gate": 1e9, "max_nis": 1e12}, 100.0),
    "iterated ekf+rts": ("gps", IteratedFilterSmoother, {"max_passes": 6}, {"max_passes": 1}, 1.0),
    "ukf": ("nav", UnscentedNavigationFilter, {}, {}, 100.0),
    "factor graph": ("gps", RobustSmoother, {}, {"max_iterations": 1}, 1.0),
    "isam2": ("gps", RobustSmoother, {"incremental": {"chunk": 600.0}},
              {"incremental": {"chunk": 600.0, "final_steps": 1, "tolerance": 1e-12}}, 1.0),
    "sgp4 fit": ("nav-far", SGP4Fit, {"max_iterations": 20}, {"max_iterations": 1}, 1.0),
}


def _run(name, data, crippled=False):
    """The same two lines for every estimator: its problem, then ``Estimator(problem, **options).solve()``."""
    problem, estimator, options, crippling, scale = ESTIMATOR_TABLE[name]
    pb = PROBLEMS[problem](data)
    if crippled:
        pb.measurements.sigma = pb.measurements.sigma / scale      # data weighted 100x too high: inconsistent
    return estimator(pb, **(crippling if crippled else options)).solve()


ESTIMATORS = list(ESTIMATOR_TABLE)


@pytest.fixture(scope="module")
def solutions(data):
    return {name: _run(name, data) for name in ESTIMATORS}


@pytest.mark.parametrize("name", ESTIMATORS)
def test_fields_shapes_and_meaning(solutions, data, name):
    sol = solutions[name]
    assert isinstance(sol, Solution)
    n = len(sol.names)
    assert sol.values.shape == (n,) and sol.apriori.shape == (n,) and sol.covariance.shape == (n, n)
    assert np.all(np.isfinite(sol.values)) and np.all(np.isfinite(sol.covariance))
    assert np.allclose(sol.covariance, sol.covariance.T, rtol=1e-8, atol=0)
    assert np.all(np.diag(sol.covariance)[np.diag(sol.covariance) != 0] > 0)
    rows = len(sol.kinds)
    for arr in (sol.t, sol.postfit, sol.row_sigma, sol.edited, sol.rows):
        assert len(arr) == rows
    assert sol.edited.dtype == bool and np.all(sol.row_sigma > 0)
    with pytest.raises(dataclasses.FrozenInstanceError):          # never edited after it is returned
        sol.converged = not sol.converged
    if sol.parameters is not None:                                # asked by Parameter: the same as by name
        for p, n in zip(sol.parameters, sol.names):
            assert sol.value(p) == sol.value(n)
    assert isinstance(sol.converged, bool) and sol.converged, sol.message
    assert isinstance(sol.epoch, float) and sol.t.min() - 1.0 <= sol.epoch <= sol.t.max() + 1.0
    if sol.prefit is not None:                          # signed residuals before the update, not a copy
        assert len(sol.prefit) == rows
        ok = np.isfinite(sol.prefit) & np.isfinite(sol.postfit)
        assert ok.sum() > 0.5 * rows
        assert not np.allclose(sol.prefit[ok], sol.postfit[ok], rtol=0, atol=1e-6)
    post = sol.postfit[~sol.edited & np.isfinite(sol.postfit)]
    assert np.any(post > 0) and np.any(post < 0)
    stats = sol.statistics()
    assert "chi2" in stats and all(k in stats for k in dict.fromkeys(sol.kinds))
    if name in ("ekf+rts", "ekf", "ukf", "iterated ekf+rts"):
        assert sol.nis is not None and sol.epoch_times is not None and sol.epoch_states.shape[1] >= 6


@pytest.mark.parametrize("name", ["batch", "sequential", "ekf+rts", "factor graph"])
def test_residuals_are_observed_minus_computed(solutions, data, name):
    row = data[4]
    sol = solutions[name]
    m = sol.measurements
    i = int(np.nonzero((np.abs(m.t - data[2].t[row]) < 1e-9) & (m.other == data[2].other[row])
                       & (m.kind == "gps_code"))[0][0])
    assert sol.postfit[i] > 1.5                           # the 3 m high row stands out, positive


@pytest.mark.parametrize("name", [n for n in ESTIMATORS if n != "ekf"])
def test_converged_is_computed(data, name):
    sol = _run(name, data, crippled=True)
    assert sol.converged is False and sol.message, name


def test_values_are_the_state_at_the_named_epoch(solutions, data):
    """Smoothers and batch report the epoch state, the UKF its last filtered state: each at ``epoch``."""
    truth = data[0]
    for name in ("batch", "ekf+rts", "factor graph", "ukf"):
        sol = solutions[name]
        err = np.linalg.norm(sol.values[:3] - truth.state(sol.epoch)[:3])
        assert err < 5.0, (name, sol.epoch, err)
    assert solutions["ukf"].epoch == pytest.approx(float(solutions["ukf"].epoch_times[-1]))
    assert solutions["ekf+rts"].epoch == pytest.approx(float(solutions["ekf+rts"].epoch_times[0]))
