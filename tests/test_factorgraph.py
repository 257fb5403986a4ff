"""Robust factor-graph smoother (gtsam, Huber): gross errors down-weighted without editing."""
import numpy as np
import pytest

from measurements.gps import almanac_constellation
from measurements.simulator import simulate
from models.propagation import Propagator
from od.estimation import BatchLeastSquares, Problem, RobustSmoother
from test_batch import ERR, X0, models

T = 2 * 3600.0
OUTLIERS = {"outlier_fraction_code": 0.01, "outlier_min": 5.0, "outlier_max": 50.0,     # 1 % of pseudoranges, 5-50 m
            "outlier_fraction_phase": 0.002, "phase_outlier_min": 1.0, "phase_outlier_max": 5.0}   # a few phase outliers


@pytest.fixture(scope="module")
def runs():
    truth_model, est = models()
    truth = Propagator(truth_model).propagate(X0, T)
    gps = almanac_constellation(est.rotation)
    ts = np.linspace(0.0, T, 200)

    def rms(traj):
        return float(np.sqrt(np.mean(np.sum((traj.state(ts)[:, :3] - truth.state(ts)[:, :3]) ** 2, 1))))
    clean, _ = simulate({"S": truth}, truth_model.rotation, {"slr": {"enabled": False}}, seed=31)
    dirty, rep = simulate({"S": truth}, truth_model.rotation, {"slr": {"enabled": False}, "gps": OUTLIERS}, seed=31)
    out = {"outliers": rep.corrupted}
    for lab, meas in (("clean", clean), ("dirty", dirty)):
        sol = RobustSmoother(Problem(est, X0 + ERR, meas, gps=gps, kinds=("gps_code", "gps_phase"))).solve()
        out[f"robust {lab}"] = (rms(sol.trajectory), sol)
        lsq = BatchLeastSquares(Problem(est, X0 + ERR, meas, gps=gps), edit_sigma=np.inf).solve()
        out[f"lsq {lab}"] = (rms(lsq.trajectory), lsq)
    inc = RobustSmoother(Problem(est, X0 + ERR, dirty, gps=gps, kinds=("gps_code", "gps_phase"))).solve_incremental(chunk=600.0)
    out["isam2 dirty"] = (rms(inc.trajectory), inc)
    return out


def test_robust_smoother_is_accurate_on_clean_data(runs):
    r, sol = runs["robust clean"]
    assert r < 0.01 and sol.converged
    assert abs(r / runs["lsq clean"][0] - 1) < 0.3                       # same answer as least squares


def test_gross_errors_barely_move_the_robust_smoother(runs):
    assert sum(runs["outliers"].values()) > 20
    assert runs["robust dirty"][0] < 1.5 * runs["robust clean"][0]


def test_unedited_least_squares_degrades_at_least_fivefold(runs):
    assert runs["lsq dirty"][0] > 5 * runs["lsq clean"][0]


def test_outliers_get_small_weights(runs):
    from measurements.container import FLAG_OUTLIER
    _, sol = runs["robust dirty"]
    m = sol.measurements
    bad = (m.flag & FLAG_OUTLIER) > 0
    assert np.median(sol.weights[bad]) < 0.2 and np.median(sol.weights[~bad]) == 1.0


def test_isam2_incremental_estimate_matches_the_batch_smoother(runs):
    """The robust problem fed to iSAM2 in 10-minute blocks: an estimate after every block, and at
    the end the batch (Levenberg-Marquardt) answer to a small fraction of its sigma."""
    r, inc = runs["isam2 dirty"]
    _, batch = runs["robust dirty"]
    assert inc.converged, inc.message
    hist = inc.history
    assert len(hist) == 12 and all(b["t"] > a["t"] for a, b in zip(hist, hist[1:]))
    sig = np.sqrt(np.diag(batch.covariance))[:6]
    assert np.all(np.abs(inc.values[:6] - batch.values[:6]) < 0.3 * sig), (inc.values[:6] - batch.values[:6]) / sig
    assert r < 1.5 * runs["robust clean"][0]                              # still robust to the gross errors
    assert np.all(np.isfinite(inc.covariance)) and np.all(np.diag(inc.covariance) > 0)
    # the running estimate approaches the final one as data arrive
    err = [np.linalg.norm(h["x0"][:3] - inc.values[:3]) for h in hist]
    assert err[-1] < 0.2 * err[0] or err[0] < 1e-3
