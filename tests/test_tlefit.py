"""SGP4 mean-element fitting against numerically integrated GRACE-like states."""
import numpy as np
import pytest

from conftest import EPOCH, GM, grace_like_model
from models.elements import kepler_to_cartesian
from models.propagator import Propagator
from models.tle import SGP4, TLE
from od.tlefit import FitError, fit_tle, fit_trajectory


@pytest.fixture(scope="module")
def pair():
    """Two GRACE-like satellites 220 km apart (same orbit and ballistic properties) for 1.5 days, 60x60."""
    out = []
    for M in (0.1, 0.1 - 0.032):
        model = grace_like_model(degree=60, burns=False, empirical=False, estimate=False)
        x0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, M], GM)
        out.append(Propagator(model).propagate(x0, 1.5 * 86400.0))
    return out


def test_fit_gives_a_valid_tle_and_a_few_hundred_metres_rms(pair):
    f = fit_trajectory(pair[0], EPOCH)
    assert f.converged
    l1, l2 = f.tle.lines()
    back = TLE.from_lines(l1, l2)
    assert abs(back.mean_motion - f.tle.mean_motion) < 1e-8
    assert f.rms_position_m < 350.0                   # 60x60 truth, drag, SRP, Sun/Moon; six orbits
    # SGP4 from the written TLE reproduces the fitted trajectory (TEME -> GCRF included)
    t = np.array([0.0, 3000.0, 6000.0])
    r, _ = SGP4(back).gcrf(EPOCH + t)
    assert np.linalg.norm(r[0] - pair[0].state(t)[:, :3], axis=1).max() < 1500.0
    assert 6860e3 < f.mean_sma_m < 6890e3 and f.mean_sma_sigma_m < 20.0


def test_bstar_free_fits_better_than_fixed(pair):
    free = fit_trajectory(pair[0], EPOCH, fit_bstar=True)
    fixed = fit_trajectory(pair[0], EPOCH, fit_bstar=False, bstar=0.0)
    assert fixed.tle.bstar == 0.0 and free.tle.bstar != 0.0
    assert free.rms_position_m < fixed.rms_position_m


def test_mean_sma_difference_scatter_below_half_a_metre(pair):
    """Fits started at eight times of a day: the mean semi-major-axis difference of the pair is smooth."""
    da = []
    for start in np.arange(0.0, 86400.0, 10800.0):
        a = fit_trajectory(pair[0], EPOCH, start=start).mean_sma_m
        b = fit_trajectory(pair[1], EPOCH, start=start).mean_sma_m
        da.append(a - b)
    da = np.array(da)
    assert np.std(da) < 0.5, da


def test_fit_to_another_epoch_and_from_samples(pair):
    t = np.arange(0.0, 34000.0, 600.0)
    f = fit_tle(t, pair[1].state(t), EPOCH, tle_epoch=t[10])
    assert abs((f.tle.epoch - (EPOCH + t[10]))) < 1e-3


def test_fit_failures_say_why(pair):
    t = np.arange(0.0, 1800.0, 600.0)
    with pytest.raises(FitError, match="at least 4 samples"):
        fit_tle(t, pair[0].state(t), EPOCH)
    t = np.arange(0.0, 34000.0, 600.0)
    x = pair[0].state(t)
    x[5, :3] *= 0.9                                  # inside the Earth
    with pytest.raises(FitError, match="below the Earth's surface"):
        fit_tle(t, x, EPOCH)
    with pytest.raises(FitError, match="coincide with a sample"):
        fit_tle(t, pair[0].state(t), EPOCH, tle_epoch=123.0)
