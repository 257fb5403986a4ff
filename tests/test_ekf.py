"""The EKF tells the truth about itself: gross errors among clean ranges are edited, a start far from
the truth is reported as not converged (or recovered from), and a clean run is consistent."""
import numpy as np
import pytest

from conftest import GM, grace_like_model
from measurements.gps import almanac_constellation
from measurements.simulator import simulate
from models.elements import kepler_to_cartesian
from models.forces import EmpiricalAcceleration
from models.propagation import Propagator
from od.estimation import BatchLeastSquares, ExtendedKalmanFilter, Problem

T = 2 * 3600.0
X0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)
ERR = np.array([10.0, -8.0, 6.0, 0.01, -0.01, 0.005])


def _model():
    m = grace_like_model(degree=20, burns=False, empirical=False, estimate=False)
    m.components.append(EmpiricalAcceleration([(0.0, T + 1.0)], estimated=True, sigma=5e-9))
    return m


@pytest.fixture(scope="module")
def case():
    truth_model = grace_like_model(degree=20, burns=False, empirical=False, estimate=False)
    truth = Propagator(truth_model).propagate(X0, T)
    meas, _ = simulate({"S": truth}, truth_model.rotation, {"slr": {"enabled": False}}, seed=61)
    return truth, truth_model, meas


def _ekf(meas, x0, **kw):
    model = _model()
    pb = Problem(model, x0, meas, gps=almanac_constellation(model.rotation), kinds=("gps_code", "gps_phase"),
                 sigma_x0=(30.0, 30.0, 30.0, 0.03, 0.03, 0.03), ambiguity_sigma=10.0)
    return ExtendedKalmanFilter(pb, **kw).solve()


def _inject(meas, size, count=20, seed=0):
    """``count`` code rows made ``size`` metres long, at distinct epochs after the first ten minutes."""
    m = meas.subset(np.ones(len(meas), bool))
    rng = np.random.default_rng(seed)
    code = np.nonzero((m.kind == "gps_code") & (m.t > 600.0))[0]
    picked, epochs = [], set()
    for i in rng.permutation(code):
        if m.t[i] not in epochs:
            picked.append(i)
            epochs.add(m.t[i])
        if len(picked) == count:
            break
    m.value[picked] += size * rng.choice([-1.0, 1.0], count)
    return m, np.array(picked)


@pytest.mark.parametrize("size", [50.0, 1000.0])
def test_injected_outliers_are_edited(case, size):
    truth, _, meas = case
    dirty, bad = _inject(meas, size)
    sol = _ekf(dirty, X0 + ERR)
    m = sol.measurements
    key = {(round(t, 6), o, k): i for i, (t, o, k) in enumerate(zip(m.t, m.other, m.kind))}
    idx = np.array([key[(round(dirty.t[i], 6), dirty.other[i], "gps_code")] for i in bad])
    caught = np.mean(sol.edited[idx])
    clean = np.ones(len(m), bool)
    clean[idx] = False
    false_edits = np.mean(sol.edited[clean])
    assert caught >= 0.95, caught
    assert false_edits < 0.01, false_edits
    assert sol.converged, sol.message


def test_clean_run_is_consistent_and_edits_almost_nothing(case):
    truth, _, meas = case
    sol = _ekf(meas, X0 + ERR)
    assert sol.converged, sol.message
    assert np.mean(sol.edited) < 0.01
    assert 0.5 < np.nanmedian(sol.nis) < 2.0
    err = np.linalg.norm(sol.epoch_states[:, :3] - truth.state(sol.epoch_times)[:, :3], axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 0.05


def test_a_start_1000_km_off_is_not_reported_as_converged(case):
    truth, _, meas = case
    sol = _ekf(meas, X0 + np.array([1e6, 0, 0, 0, 0, 0]))
    model = _model()
    batch = BatchLeastSquares(Problem(model, X0 + ERR, meas, gps=almanac_constellation(model.rotation))).solve()
    ts = sol.epoch_times
    err = np.sqrt(np.mean(np.sum((sol.epoch_states[:, :3] - truth.state(ts)[:, :3]) ** 2, 1)))
    batch_err = np.sqrt(np.mean(np.sum((batch.trajectory.state(ts)[:, :3] - truth.state(ts)[:, :3]) ** 2, 1)))
    if sol.converged:                                  # then it must have recovered
        assert err <= 2 * batch_err + 0.01, (err, batch_err)
    else:
        assert sol.message
