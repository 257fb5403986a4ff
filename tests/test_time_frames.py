"""Time scales, Earth rotation, TEME, RTN and orbital elements."""
import erfa
import numpy as np
import pytest

from models.elements import (cartesian_to_equinoctial, cartesian_to_kepler, equinoctial_to_cartesian,
                             kepler_to_cartesian, kepler_to_equinoctial)
from models.frames import (ConstantRateRotation, GMSTRotation, IAU2006Rotation, geodetic_from_itrf, rtn_matrix,
                           teme_to_gcrf, to_rtn)
from models.time import Epoch

GM = 3.986004415e14


def test_scales_and_leap_seconds():
    t = Epoch("2004-09-29T00:00:00")
    assert t.iso("TAI") == "2004-09-29T00:00:32.000000"
    assert t.iso("TT") == "2004-09-29T00:01:04.184000"
    assert t.iso("GPS") == "2004-09-29T00:00:13.000000"
    # across the 2016-12-31 leap second: two SI seconds after 23:59:59 is 00:00:00
    t2 = Epoch("2016-12-31T23:59:59") + 2.0
    assert t2.iso("UTC") == "2017-01-01T00:00:00.000000"
    assert Epoch("2017-01-01T00:00:00") - Epoch("2016-12-31T00:00:00") == 86401.0


def test_mjd_jd_and_arithmetic():
    t = Epoch.from_mjd(53277.25, "UTC")
    assert t.iso() == "2004-09-29T06:00:00.000000"
    assert abs(float(t.mjd("UTC")) - 53277.25) < 1e-12
    ts = t + np.arange(5) * 3600.0
    assert ts.shape == (5,)
    assert np.allclose(ts - t, np.arange(5) * 3600.0)
    # picosecond-level differences survive long spans
    a = Epoch("2000-01-01T12:00:00")
    b = a + 1e9 + 1e-9
    assert abs((b - a) - (1e9 + 1e-9)) < 1e-6
    jd1, jd2 = t.jd("TT")
    assert abs((jd1 - 2400000.5 + jd2) - (53277.25 + 64.184 / 86400)) < 1e-12


def test_bad_epoch_strings():
    with pytest.raises(ValueError, match="cannot parse"):
        Epoch("29/09/2004")
    with pytest.raises(ValueError, match="out of range"):
        Epoch("2004-13-01T00:00:00")
    with pytest.raises(ValueError, match="time scale"):
        Epoch("2004-09-29T00:00:00", scale="XYZ")


def test_iau2006_matches_erfa_c2t():
    e = Epoch("2004-09-29T00:00:00")
    rot = IAU2006Rotation(e)
    for t in (0.0, 1234.5, 5 * 86400 + 17.0):
        ee = e + t
        tt = ee.jd("TT")
        xp, yp, ut1_tai, dx, dy = rot.eop.at(ee.mjd("UTC"))
        ut = ee.jd("TAI")
        x, y = erfa.xy06(*tt)
        m2 = erfa.c2txy(tt[0], tt[1], ut[0], ut[1] + ut1_tai / 86400, x + dx, y + dy, xp, yp)
        assert np.abs(rot.matrix(t) - m2).max() < 1e-12


def test_rotation_models_agree_roughly():
    e = Epoch("2004-09-29T00:00:00")
    r = np.array([7e6, 0, 0])
    a = IAU2006Rotation(e, eop=None).gcrf_to_itrf(100.0, r)
    b = GMSTRotation(e).gcrf_to_itrf(100.0, r)
    # GMST (equinox-based) and IAU 2006 (CIO) differ by precession-nutation: ~ 0.1 deg for 2004
    ang = np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
    assert ang < 0.2
    grm = ConstantRateRotation(e, 100.3399460)
    m = grm.matrix(0.0)
    assert np.isclose(np.degrees(np.arctan2(m[0, 1], m[0, 0])), 100.3399460)
    v = np.array([0.0, 7.5e3, 0.0])
    ri, vi = grm.gcrf_to_itrf(10.0, r, v)
    r2, v2 = grm.itrf_to_gcrf(10.0, ri, vi)
    assert np.allclose(r2, r) and np.allclose(v2, v, atol=1e-9)


def test_teme_to_gcrf_is_a_small_rotation():
    e = Epoch("2004-09-29T00:00:00")
    r = np.array([7e6, 1e5, 2e5])
    v = np.array([10.0, 7.5e3, 0.0])
    rg, vg = teme_to_gcrf(e, r, v)
    assert abs(np.linalg.norm(rg) - np.linalg.norm(r)) < 1e-6
    ang = np.arccos(rg @ r / np.linalg.norm(r) ** 2)
    assert 1e-4 < ang < 1e-2          # precession since J2000 (~0.07 deg in 2004)
    assert abs(np.linalg.norm(vg) - np.linalg.norm(v)) < 1e-6


def test_rtn():
    r = np.array([7e6, 0, 0])
    v = np.array([0, 7.5e3, 10.0])
    m = rtn_matrix(r, v)
    assert np.allclose(m @ m.T, np.eye(3))
    assert np.allclose(to_rtn(r, v, np.array([1.0, 0, 0])), [1, 0, 0])
    assert to_rtn(r, v, v)[1] > 0


def test_geodetic_height():
    for r in (np.array([6878137.0, 1e5, 3e6]), np.array([0, 0, 6.9e6]), np.array([3e6, -3e6, -5e6])):
        lon, lat, h = erfa.gc2gde(6378137.0, 1 / 298.257223563, r)
        lat2, lon2, h2 = geodetic_from_itrf(r)
        assert abs(h2 - h) < 1e-6 and abs(lat2 - lat) < 1e-12


@pytest.mark.parametrize("kep", [
    [7e6, 0.001, np.radians(89), 0.3, 0.2, 0.1],
    [7e6, 0.0, np.radians(90), 0.3, 0.0, 1.1],       # circular polar
    [7e6, 0.01, 0.0, 0.0, 0.5, 1.1],                 # equatorial
    [7e6, 0.0, 0.0, 0.0, 0.0, 2.0],                  # circular equatorial
    [2.6e7, 0.7, np.radians(63.4), 5.0, 4.7, 3.0],   # Molniya
])
def test_element_round_trips(kep):
    x = kepler_to_cartesian(kep, GM)
    k2 = cartesian_to_kepler(x, GM)
    assert np.abs(kepler_to_cartesian(k2, GM) - x).max() < 1e-6
    eq = cartesian_to_equinoctial(x, GM)
    assert np.abs(equinoctial_to_cartesian(eq, GM) - x).max() < 1e-6
    assert np.allclose(kepler_to_equinoctial(k2), eq, atol=1e-9)


def test_hyperbolic_state_is_refused():
    with pytest.raises(ValueError, match="elliptic"):
        cartesian_to_kepler(np.array([7e6, 0, 0, 0, 12e3, 0]), GM)


def test_the_compiled_rtn_rows_are_the_rtn_matrix():
    """rtn_rows (one state, inside compiled kernels) and rtn_matrix (numpy, any number of states)
    are the same frame."""
    from models.frames import rtn_matrix, rtn_rows
    rng = np.random.default_rng(5)
    r = rng.normal(size=(50, 3)) * 7e6
    v = rng.normal(size=(50, 3)) * 7e3
    M = rtn_matrix(r, v)
    for k in range(50):
        out = np.empty((3, 3))
        rtn_rows(r[k], v[k], out)
        assert np.allclose(out, M[k], atol=1e-15)
    assert np.allclose(M @ np.swapaxes(M, -1, -2), np.eye(3), atol=1e-14)
    assert np.allclose(rtn_matrix(r[0], v[0]), M[0])
