"""Jacchia 1971 thermosphere with Roberts' (1971) analytic integration (Jacchia-Roberts).

The GRM drag-free study's model ("Jacchia 1971 with modifications by Roberts").
Steps, as in Jacchia (1971, SAO SR 332), Roberts (1971) and GTDS:

1. exospheric temperature: night-time minimum Tc = 379 + 3.24 F10bar + 1.3 (F10 - F10bar),
   diurnal bulge T_l = Tc (1 + 0.3 [sin^2.2(theta) + (cos^2.2(eta) - sin^2.2(theta)) cos^3(tau/2)]),
   geomagnetic heating dT = 28 Kp + 0.03 exp(Kp) (14 Kp + 0.02 exp(Kp) below 200 km);
2. temperature profile: 183 K at 90 km, inflection temperature Tx at 125 km,
   Roberts' exponential approach to T_inf above;
3. densities: above 125 km each species (N2, O2, O, Ar, He; H above 500 km) in
   diffusive equilibrium, in closed form (Roberts eq. 25) from the 125 km values
   (polynomials in T_inf); 100-125 km diffusion from 100 km and 90-100 km
   mixing from the 90 km density, both integrated numerically here (Gauss-Legendre)
   over the same temperature profile, which keeps the density continuous at 100 km;
4. corrections: semi-annual, seasonal-latitudinal (lower thermosphere and helium),
   geomagnetic below 200 km.

Validation (``tests/test_jacchia.py``): GMAT R2018a values above 100 km.  GMAT's 90-100 km
branch rises with height and drops six-fold at 100.1 km; that branch is not reproduced.
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit
from models.frames import geodetic_from_itrf
from models.spaceweather import celestrak_space_weather, kp_from_ap
from models.time import Epoch

from .base import Atmosphere

RSTAR = 8.31432          # J/(K mol)
AVOGADRO = 6.022045e23
RA = 6356.766            # km
G0 = 9.80665
M0 = 28.960
T1, Z1, ZX = 183.0, 90.0, 125.0
RHO1 = 3.46e-9 * 1e3     # kg/m^3 at 90 km
SPECIES = ("N2", "O2", "O", "Ar", "He")
MASS = np.array([28.0134, 31.9988, 15.9994, 39.9480, 4.0026])          # g/mol
MASS_H = 1.00797
ALPHA = np.array([0.0, 0.0, 0.0, 0.0, -0.38])                           # thermal diffusion
MU = np.array([0.78110, 0.161778, 0.095544, 0.0093432, 0.61471e-5])     # composition factors at 100 km
# mean molecular mass 90-100 km (GTDS eq. 4-104)
_MOL = np.array([-435093.363387, 28275.5646391, -765.33466108, 11.043387545, -0.08958790995, 0.00038737586,
                 -0.000000697444])
_CA = np.array([-89284375.0, 3542400.0, -52687.5, 340.5, -0.8])
_LA = np.array([0.1031445e5, 0.2341230e1, 0.1579202e-2, -0.1252487e-5, 0.2462708e-9])
# log10 of the number densities [1/cm^3 -> via /Av g] at 125 km as polynomials in T_inf
_D125 = np.array([
    [0.1093155e2, 0.1186783e-2, -0.1677341e-5, 0.1420228e-8, -0.7139785e-12, 0.1969715e-15, -0.2296182e-19],
    [0.9924237e1, 0.1600311e-2, -0.2274761e-5, 0.1938454e-8, -0.9782183e-12, 0.2698450e-15, -0.3131808e-19],
    [0.1097083e2, 0.6118742e-4, -0.1165003e-6, 0.9239354e-10, -0.3490739e-13, 0.5116298e-17, 0.0],
    [0.8049405e1, 0.2382822e-2, -0.3391366e-5, 0.2909714e-8, -0.1481702e-11, 0.4127600e-15, -0.4837461e-19],
    [0.7646886e1, -0.4383486e-3, 0.4694319e-6, -0.2894886e-9, 0.9451989e-13, -0.1270838e-16, 0.0]])
_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)

@kernel_jit
def _poly(x, c):
    s = 0.0
    for k in range(c.size - 1, -1, -1):
        s = s * x + c[k]
    return s


@kernel_jit
def wrap_pi(angle):
    """The angle on (-pi, pi]."""
    two_pi = 2.0 * math.pi
    a = angle - two_pi * math.floor((angle + math.pi) / two_pi)        # [-pi, pi)
    return a + two_pi if a <= -math.pi else a


@kernel_jit
def exospheric_temperature(f107, f107a, kp, lat, dec_sun, hour_angle, height_km):
    tc = 379.0 + 3.24 * f107a + 1.3 * (f107 - f107a)
    eta = abs(lat - dec_sun) / 2.0
    theta = abs(lat + dec_sun) / 2.0
    # the hour angle and tau on one branch, (-pi, pi]: cos^3(tau / 2) is odd in tau + 2 pi, so an
    # unwrapped angle (a difference of two atan2, in (-2 pi, 2 pi)) would give another temperature
    h = wrap_pi(hour_angle)
    tau = wrap_pi(h + math.radians(-37.0 + 6.0 * math.sin(h + math.radians(43.0))))
    c = math.cos(eta) ** 2.2
    s = math.sin(theta) ** 2.2
    tl = tc * (1.0 + 0.3 * (s + (c - s) * math.cos(tau / 2.0) ** 3))
    dt = 14.0 * kp + 0.02 * math.exp(kp) if height_km < 200.0 else 28.0 * kp + 0.03 * math.exp(kp)
    return tl + dt


@kernel_jit
def inflection_temperature(tinf):
    return 371.6678 + 0.0518806 * tinf - 294.3505 * math.exp(-0.00216222 * tinf)


@kernel_jit
def temperature(z, tx, tinf):
    """Temperature [K] at height z [km] (z >= 90)."""
    if z <= ZX:
        return tx + (tx - T1) / 35.0 ** 4 * _poly(z, _CA)
    l = _poly(tinf, _LA)
    return tinf - (tinf - tx) * math.exp(-l * ((tx - T1) / (tinf - tx)) * ((z - ZX) / (ZX - Z1)) / (RA + z))


@kernel_jit
def _gravity(z):
    return G0 * (RA / (RA + z)) ** 2


@kernel_jit
def _hydrostatic_integral(a, b, tx, tinf, mixed):
    """Integral from a to b km (Gauss-Legendre) of g / (R T) [mol/(g km)], times the mean molecular
    mass M(z) when ``mixed`` (the 90-100 km mixing region: then dimensionless per km)."""
    if b <= a:
        return 0.0
    h = 0.5 * (b - a)
    m = 0.5 * (b + a)
    s = 0.0
    for k in range(_GL_X.size):
        zz = m + h * _GL_X[k]
        f = 1e-3 * _gravity(zz) / (RSTAR * temperature(zz, tx, tinf)) * 1e3
        s += _GL_W[k] * (f * _poly(zz, _MOL) if mixed else f)
    return h * s


@kernel_jit
def _density_below_125(z, tx, tinf):
    """Total density [kg/m^3] for 90 <= z <= 125 km, by quadrature of the hydrostatic equations."""
    if z <= 100.0:
        m = _poly(z, _MOL)
        m1 = _poly(Z1, _MOL)
        return RHO1 * m / m1 * T1 / temperature(z, tx, tinf) * math.exp(-_hydrostatic_integral(Z1, z, tx, tinf, True))
    rho100 = RHO1 * _poly(100.0, _MOL) / _poly(Z1, _MOL) * T1 / temperature(100.0, tx, tinf) * \
        math.exp(-_hydrostatic_integral(Z1, 100.0, tx, tinf, True))
    t100 = temperature(100.0, tx, tinf)
    tz = temperature(z, tx, tinf)
    g_int = _hydrostatic_integral(100.0, z, tx, tinf, False)
    rho = 0.0
    for i in range(5):
        rho += rho100 * MASS[i] / M0 * MU[i] * (t100 / tz) ** (1.0 + ALPHA[i]) * math.exp(-MASS[i] * g_int)
    return rho


@kernel_jit
def _species_above_125(z, tx, tinf):
    """(densities of N2, O2, O, Ar, He [kg/m^3], H [kg/m^3]) at z > 125 km (Roberts eq. 25)."""
    tz = temperature(z, tx, tinf)
    l = _poly(tinf, _LA)
    gamma = G0 * RA ** 2 / (RSTAR * l * tinf) * (tinf - tx) / (tx - T1) * (ZX - Z1) / (RA + ZX)
    rho = np.empty(5)
    for i in range(5):
        rho125 = MASS[i] * 10.0 ** _poly(tinf, _D125[i]) / AVOGADRO * 1e3      # g/cm^3 -> kg/m^3
        gi = gamma * MASS[i]
        rho[i] = rho125 * (tx / tz) ** (1.0 + ALPHA[i] + gi) * ((tinf - tz) / (tinf - tx)) ** gi
    rho_h = 0.0
    if z > 500.0:
        t500 = temperature(500.0, tx, tinf)
        lt = math.log10(t500)
        rho500 = MASS_H / AVOGADRO * 10.0 ** (73.13 - (39.4 - 5.5 * lt) * lt) * 1e3
        gh = MASS_H * gamma
        rho_h = rho500 * (t500 / tz) ** (1.0 + gh) * ((tinf - tz) / (tinf - t500)) ** gh
    return rho, rho_h


@kernel_jit
def density_of(jd_utc, lat, height_km, dec_sun, hour_angle, f107, f107a, kp):
    """Total density [kg/m^3], compiled (height 90..2500 km; zero above; NaN below 90 km)."""
    z = height_km
    if z < Z1:
        return math.nan
    if z > 2500.0:
        return 0.0
    tinf = exospheric_temperature(f107, f107a, kp, lat, dec_sun, hour_angle, z)
    tx = inflection_temperature(tinf)
    # corrections (log10 density)
    d_geo = 0.012 * kp + 1.2e-5 * math.exp(kp) if z < 200.0 else 0.0
    phi = (jd_utc - 2436204.5) / 365.2422
    tau_sa = phi + 0.09544 * ((0.5 * (1.0 + math.sin(2 * math.pi * phi + 6.035))) ** 1.65 - 0.5)
    f_z = (5.876e-7 * z ** 2.331 + 0.06328) * math.exp(-0.002868 * z)
    g_t = 0.02835 + (0.3817 + 0.17829 * math.sin(2 * math.pi * tau_sa + 4.137)) * math.sin(4 * math.pi * tau_sa + 4.259)
    sl = math.sin(lat)
    d_lt = 0.014 * (z - 90.0) * math.exp(-0.0013 * (z - 90.0) ** 2) * math.sin(2 * math.pi * phi + 1.72) * sl * abs(sl)
    corr = 10.0 ** (d_geo + f_z * g_t + d_lt)
    if z <= ZX:
        return corr * _density_below_125(z, tx, tinf)
    rho, rho_h = _species_above_125(z, tx, tinf)
    if dec_sun != 0.0:
        d_he = 0.65 / math.radians(23.439291) * abs(dec_sun) * (
            math.sin(math.pi / 4 - lat * dec_sun / (2 * abs(dec_sun))) ** 3 - 0.35355)
        rho[4] *= 10.0 ** d_he
    return corr * (np.sum(rho) + rho_h)


def jacchia_roberts(jd_utc, lat, height_km, dec_sun, hour_angle, f107, f107a, kp):
    """Total density [kg/m^3] (height 90..2500 km; zero above, error below 90 km)."""
    if height_km < Z1:
        raise ValueError(f"Jacchia-Roberts is defined from 90 km up (height {height_km:.1f} km)")
    return float(density_of(float(jd_utc), float(lat), float(height_km), float(dec_sun), float(hour_angle),
                            float(f107), float(f107a), float(kp)))


class JacchiaRoberts(Atmosphere):
    """Jacchia 1971 / Roberts atmosphere bound to an epoch.

    ``space_weather``: :class:`models.spaceweather.FixedSpaceWeather` (Kp from its Ap)
    or the CelesTrak history (default; F10.7 of the previous day, 81-day mean,
    Kp 3 hours earlier).
    """
    needs_sun = True

    def __init__(self, epoch: Epoch, space_weather=None):
        self.epoch = Epoch(epoch)
        self.sw = space_weather if space_weather is not None else celestrak_space_weather()
        self._mjd0 = float(self.epoch.mjd("UTC"))

    def _indices(self, mjd):
        f107, f107a, ap = self.sw.at(mjd)
        kp = self.sw.kp_at(mjd - 0.125) if hasattr(self.sw, "kp_at") else kp_from_ap(float(ap[1]))
        return f107, f107a, kp

    def density(self, t, r_itrf, sun_gcrf=None, r_gcrf=None):
        if sun_gcrf is None or r_gcrf is None:
            raise ValueError("Jacchia-Roberts needs the Sun and the inertial position")
        lat, _, h = geodetic_from_itrf(r_itrf)
        mjd = self._mjd0 + float(t) / 86400.0
        f107, f107a, kp = self._indices(mjd)
        dec = math.atan2(sun_gcrf[2], math.hypot(sun_gcrf[0], sun_gcrf[1]))
        hour_angle = math.atan2(r_gcrf[1], r_gcrf[0]) - math.atan2(sun_gcrf[1], sun_gcrf[0])
        return jacchia_roberts(mjd + 2400000.5, float(lat), float(h) / 1e3, dec, hour_angle, f107, f107a, kp)
