"""GRACE formation-keeping analytics (Kirschner, Montenbruck, Bettadpur): eqs. (1)-(6), Tables 1-2.

Notation: L along-track separation [m], Da difference of the mean semi-major axes (leading minus
trailing) [m], DB difference of the ballistic coefficients B = cD A / m [m^2/kg], rho density
[kg/m^3], a semi-major axis [m], n mean motion [1/s].

>>> round(da_max(1.56e-5, 2.35e-12, 6878e3, 100e3), 1)
15.2
>>> round(cycle_time(1.56e-5, 2.35e-12, 6878e3, 0.0011, 100e3) / 86400)
185
"""
from __future__ import annotations

import math

import numpy as np

from models.constants import G0

R_EARTH = 6378137.0


def along_track_drift_rate(n, da):
    """Eq. (1): dL/dt = a dn = -3/2 n Da [m/s] (about 150 m/day per metre of Da at 500 km)."""
    return -1.5 * n * da


def da_rate(dB, rho, a, n):
    """Eq. (2): dDa/dt = -DB rho v^2 / n = -DB rho a^2 n [m/s]."""
    return -dB * rho * a * a * n


def separation(L0, da, dB, rho, a):
    """Eq. (4): L = L0 + 3/4 Da^2 / (DB rho a^2) (constant density)."""
    return L0 + 0.75 * da * da / (dB * rho * a * a)


def da_max(dB, rho, a, width):
    """Eq. (5): the semi-major axis offset of the leading spacecraft at the start of a cycle [m]."""
    return math.sqrt(4.0 / 3.0 * dB * rho * a * a * width)


def cycle_time(dB, rho, a, n, width):
    """Eq. (6): time between correction manoeuvres [s].

    t_cyc = 2 Da_max / |dDa/dt| = sqrt(16/3 (L_max - L_min) / (DB rho a^2 n^2)); the extracted
    paper text squares the box width, which would give ~58,000 days for the Table 2 inputs instead
    of the tabulated 185 days.
    """
    return math.sqrt(16.0 / 3.0 * width / (dB * rho * a * a * n * n))


def pitch_angle_deg(separation_m, altitude_m, r_earth=R_EARTH):
    """Table 1: pitch that points the K-band boresight at the partner on the same circular orbit,
    half the angle the chord subtends at the Earth's centre: asin(L / 2r)."""
    return math.degrees(math.asin(separation_m / (2.0 * (r_earth + altitude_m))))


def correction_burn(da, a, mass, thrust, isp, gm=3.986004415e14):
    """The manoeuvre that removes a semi-major axis offset: dv = v Da / (2a), propellant from the rocket
    equation with ``isp``, duration at ``thrust``.  Returns (dv [m/s], propellant [kg], duration [s])."""
    v = math.sqrt(gm / a)
    dv = v * abs(da) / (2.0 * a)
    fuel = mass * (1.0 - math.exp(-dv / (isp * G0)))
    return dv, fuel, mass * dv / thrust


def table1(separations_km=(100, 170, 270, 500), altitudes_km=(300, 500)):
    """Table 1 as {altitude_km: [pitch_deg, ...]}."""
    return {h: [round(pitch_angle_deg(L * 1e3, h * 1e3), 2) for L in separations_km] for h in altitudes_km}


def table2_prediction(dB=1.56e-5, rho=2.35e-12, a=6878e3, n=0.0011, width=100e3):
    """Table 2's prediction row: (Da_max [m], t_cyc [days])."""
    return da_max(dB, rho, a, width), cycle_time(dB, rho, a, n, width) / 86400.0


def phase_plane(dB, rho, a, n, width, L_min, points=201):
    """The ideal L-Da parabola of one cycle (Fig. 4): arrays (Da [m], L [m], t [s])."""
    dmax = da_max(dB, rho, a, width)
    da = np.linspace(dmax, -dmax, points)
    t = (dmax - da) / (dB * rho * a * a * n)
    return da, separation(L_min, da, dB, rho, a), t
