"""Jacchia 1971 / Roberts atmosphere against GMAT R2018a values (2017-01-01 00:00 UTC, 45 N, 0 E, F10.7 = 100)."""
import math

import erfa
import numpy as np
import pytest

from models.atmosphere import FixedSpaceWeather, make_atmosphere
from models.ephemeris import DE421Ephemeris
from models.atmosphere.jacchia import JacchiaRoberts, jacchia_roberts, kp_from_ap, temperature, inflection_temperature
from models.time import Epoch

HEIGHTS = [100.1, 110.5, 125.0, 125.1, 300.0, 700.0, 1500.0]
GMAT = {   # g/cm^3; GMAT's 90-100 km branch (rising with height, six-fold drop at 100.1 km) is not used
    1: [6.28941e-10, 1.11456e-10, 1.46126e-11, 1.44428e-11, 9.08858e-15, 8.51674e-18, 2.86915e-19],
    4: [6.83540e-10, 1.21240e-10, 1.60849e-11, 1.58997e-11, 1.30609e-14, 1.34785e-17, 4.00464e-19],
    9: [9.75634e-10, 1.73699e-10, 2.41828e-11, 2.39097e-11, 3.52129e-14, 1.28622e-16, 1.97775e-18],
}


@pytest.fixture(scope="module")
def geometry():
    e = Epoch("2017-01-01T00:00:00")
    s = DE421Ephemeris(e).sun(0.0)
    dec = math.atan2(s[2], math.hypot(s[0], s[1]))
    ra = math.atan2(s[1], s[0])
    jd = 2457754.5
    return jd, dec, erfa.gmst82(jd, 0.0) - ra


@pytest.mark.parametrize("kp", [1, 4, 9])
def test_against_gmat(geometry, kp):
    jd, dec, H = geometry
    for h, ref in zip(HEIGHTS, GMAT[kp]):
        rho = jacchia_roberts(jd, math.radians(45.0), h, dec, H, 100.0, 100.0, kp)
        assert abs(rho / (ref * 1e3) - 1) < 1e-3, (kp, h)


def test_continuous_through_100_and_125_km(geometry):
    jd, dec, H = geometry
    for z in (100.0, 125.0):
        lo = jacchia_roberts(jd, 0.3, z - 1e-6, dec, H, 150.0, 150.0, 3.0)
        hi = jacchia_roberts(jd, 0.3, z + 1e-6, dec, H, 150.0, 150.0, 3.0)
        assert abs(hi / lo - 1) < 2e-3
    # monotonic decrease with height
    zs = np.linspace(90.0, 1000.0, 300)
    rho = [jacchia_roberts(jd, 0.3, z, dec, H, 150.0, 150.0, 3.0) for z in zs]
    assert np.all(np.diff(rho) < 0)


def test_temperature_profile():
    tinf = 1000.0
    tx = inflection_temperature(tinf)
    assert abs(temperature(90.0, tx, tinf) - 183.0) < 1e-9
    assert abs(temperature(125.0, tx, tinf) - tx) < 1e-9
    assert abs(temperature(2000.0, tx, tinf) - tinf) < 1.0


@pytest.mark.parametrize("date, lo, hi", [("1991-03-21T00:00:00", 6e-10, 17e-10),     # high activity
                                           ("1996-06-21T00:00:00", 3.5e-10, 11.5e-10)])  # low activity
def test_grm_density_range_at_160_km(date, lo, hi):
    """GRM study sec. 4.4.2 (its Figs. 4.8-4.9): density at 160 km over latitude and local time.

    The study predicted the 1990s flux from 1975-1986 data; here the real CelesTrak indices of
    those dates are used, so the extremes are asked to agree within 30 %."""
    e = Epoch(date)
    atm = JacchiaRoberts(e)
    eph = DE421Ephemeris(e)
    vals = []
    for t in np.linspace(0.0, 86400.0, 12, endpoint=False):
        sun = eph.sun(t)
        for lat in np.radians(np.linspace(-90, 90, 10)):
            for lon in np.radians(np.arange(0, 360, 30)):
                r = (6378137.0 + 160e3) * np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
                vals.append(atm.density(t, r, sun, r))
    assert 0.7 * lo < min(vals) < 1.3 * lo
    assert 0.7 * hi < max(vals) < 1.3 * hi


def test_factory_and_errors():
    atm = make_atmosphere("jacchia-roberts", Epoch("2004-09-29T00:00:00"))
    r = np.array([6378137.0 + 480e3, 0, 0])
    assert 5e-14 < atm.density(0.0, r, np.array([1.5e11, 0, 0]), r) < 5e-12
    with pytest.raises(ValueError, match="90 km"):
        jacchia_roberts(2457754.5, 0.0, 80.0, 0.0, 0.0, 100.0, 100.0, 1.0)
    assert kp_from_ap(0) == 0 and kp_from_ap(400) == 9 and abs(kp_from_ap(15) - 3.0) < 1e-12


def test_gridded_msis_follows_direct_nrlmsise00_and_scales():
    """The daily-grid NRLMSISE-00 used for long runs stays within the stated error of direct pymsis
    calls (no 3-hourly Ap, longitude only through local solar time), and ``scale`` multiplies it."""
    import math

    import numpy as np

    from models.atmosphere import MSIS, GriddedMSIS
    from models.time import Epoch
    ep = Epoch("2002-04-15T00:00:00")
    grid, direct = GriddedMSIS(ep, 3.0), MSIS(ep, version=0)
    rng = np.random.default_rng(7)
    ratios = []
    for _ in range(150):
        t = rng.uniform(0.0, 3 * 86400.0)
        h = rng.uniform(300e3, 700e3)
        lat, lon = math.asin(rng.uniform(-0.99, 0.99)), rng.uniform(-math.pi, math.pi)
        r = (6378137.0 + h) * np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
        ratios.append(math.log(grid.density(t, r) / direct.density(t, r)))
    ratios = np.array(ratios)
    assert np.sqrt(np.mean(ratios ** 2)) < 0.10            # measured ~5 % rms
    assert np.max(np.abs(ratios)) < 0.45                   # measured ~30 % worst (storm-time Ap)
    doubled = GriddedMSIS(ep, 1.0, scale=2.0)
    r = 6878137.0 * np.array([1.0, 0.0, 0.0])
    assert math.isclose(doubled.density(3600.0, r), 2.0 * grid.density(3600.0, r), rel_tol=1e-12)
    with pytest.raises(ValueError, match="scale"):
        GriddedMSIS(ep, 1.0, scale=0.0)


def _gmat_exospheric(tc, lat, dec, sat_xy, sun_xy, kp, height_km):
    """GMAT's exotherm(): the hour angle from the two vectors (acos with the sign of their cross
    product, on (-pi, pi]), tau wrapped once into [-pi, pi]; written here from its source."""
    sx, sy = sun_xy
    x, y = sat_xy
    cross = sx * y - sy * x
    ha = math.copysign(1.0, cross) * math.acos((sx * x + sy * y) / (math.hypot(sx, sy) * math.hypot(x, y)))
    tau = ha - 0.64577182325 + 0.10471975512 * math.sin(ha + 0.75049157836)
    if tau < -math.pi:
        tau += 2 * math.pi
    elif tau > math.pi:
        tau -= 2 * math.pi
    theta, eta = 0.5 * abs(lat + dec), 0.5 * abs(lat - dec)
    th22 = math.sin(theta) ** 2.2
    t1 = tc * (1.0 + 0.3 * (th22 + math.cos(0.5 * tau) ** 3 * (math.cos(eta) ** 2.2 - th22)))
    return t1 + (14.0 * kp + 0.02 * math.exp(kp) if height_km < 200.0 else 28.0 * kp + 0.03 * math.exp(kp))


def test_exospheric_temperature_at_every_local_time_and_on_every_branch():
    """The same local time gives the same temperature whatever branch its hour angle comes on (the
    difference of two atan2 lies in (-2 pi, 2 pi)), and it is GMAT's at every local time."""
    from models.atmosphere.jacchia import exospheric_temperature
    f107 = f107a = 150.0
    tc = 379.0 + 3.24 * f107a
    dec, lat, kp = math.radians(10.0), math.radians(30.0), 2.0
    a = exospheric_temperature(f107, f107a, kp, lat, dec, -4.0, 160.0)
    b = exospheric_temperature(f107, f107a, kp, lat, dec, -4.0 + 2 * math.pi, 160.0)
    assert a == pytest.approx(b, rel=1e-12)
    sun_lon = 0.7
    for lt in np.linspace(-math.pi, math.pi, 145)[1:]:
        sat_lon = sun_lon + lt
        ha = math.atan2(math.sin(sat_lon), math.cos(sat_lon)) - sun_lon          # as the toolkit forms it
        ref = _gmat_exospheric(tc, lat, dec, (math.cos(sat_lon), math.sin(sat_lon)),
                               (math.cos(sun_lon), math.sin(sun_lon)), kp, 160.0)
        for branch in (ha, ha + 2 * math.pi, ha - 2 * math.pi):
            got = exospheric_temperature(f107, f107a, kp, lat, dec, branch, 160.0)
            assert got == pytest.approx(ref, rel=1e-9), (lt, branch)
