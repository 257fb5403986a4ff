"""Laser-ranging corrections against the IERS Conventions 2010 test cases and known magnitudes."""
import math

import numpy as np
import pytest

from measurements.laser import (fcul_a, mendes_pavlis, mendes_pavlis_zenith, shapiro_delay, solid_tide_displacement,
                                standard_meteo, water_vapour_pressure)


def test_mendes_pavlis_zenith_delay_against_the_iers_case():
    """FCUL_ZD_HPA's published case (McDonald Observatory, 532 nm): the equations give 2.0e-6 more in
    both parts than the printed values (4 um, a common factor of the case's f(phi, H))."""
    zhd, zwd = mendes_pavlis_zenith(math.radians(30.67166667), 2010.344, 798.4188, 14.322, 0.532)
    assert zhd / 1.932992176591644462 - 1.0 == pytest.approx(1.96361e-6, abs=1e-10)
    assert zwd / 0.2233748255158703871e-2 - 1.0 == pytest.approx(2.00404e-6, abs=1e-10)
    assert abs(zhd + zwd - 1.935225924846803114) < 5e-6


def test_fcul_a_mapping_against_the_iers_case():
    assert fcul_a(math.radians(15.0), math.radians(30.67166667), 2075.0, 300.15) == pytest.approx(
        3.800243667312344087, rel=2e-15)
    assert fcul_a(math.pi / 2, 0.3, 100.0, 290.0) == pytest.approx(1.0, abs=1e-12)


def test_slant_delay_magnitudes():
    # sea level, 20 C, 50 %: about 2.4 m at the zenith, ~14 m at 10 degrees
    p, t, h = 1013.25, 293.15, 50.0
    z = mendes_pavlis(math.pi / 2, 0.7, 0.0, p, t, h)
    assert 2.3 < z < 2.5
    assert 13.0 < mendes_pavlis(math.radians(10.0), 0.7, 0.0, p, t, h) < 14.5
    assert water_vapour_pressure(100.0, 273.15) == pytest.approx(6.11)
    P, T, H = standard_meteo(2000.0)
    assert 790 < P < 800 and T == pytest.approx(275.15)


def test_shapiro_delay_of_lageos():
    """LAGEOS at the zenith: 5.8 mm one-way (r1 + r2 + rho = 2 r2, r1 + r2 - rho = 2 r1)."""
    d = shapiro_delay([6378e3, 0, 0], [12270e3, 0, 0])
    assert d == pytest.approx(2 * 3.986004418e14 / 299792458.0 ** 2 * math.log(24540e3 / 12756e3), rel=1e-12)
    assert 5.5e-3 < d < 6.0e-3


def test_solid_tide_step_1_against_the_iers_case():
    """DEHANTTIDEINEL's test case (2009-04-13 0h): its full model gives (77.0, 63.0, 55.2) mm; step 1
    alone is within 6 mm of it (the frequency-dependent step 2 and the out-of-phase terms)."""
    d = solid_tide_displacement([4075578.385, 931852.890, 4801570.154],
                                [137859926952.015, 54228127881.4350, 23509422341.6960],
                                [-179996231.920342, -312468450.131567, -169288918.592160])
    ref = np.array([0.07700420357108125891, 0.06304056321824967613, 0.05516568152597246810])
    assert np.max(np.abs(d - ref)) < 0.006
    assert np.linalg.norm(d) > 0.1
