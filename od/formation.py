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


def line_of_sight_angles(r_own, v_own, r_other):
    """Nominal pitch and yaw [rad] of the line of sight to the partner in the own RTN frame:
    pitch = atan2(LOS_R, |LOS_T|) (about the cross-track axis), yaw = atan2(LOS_N, |LOS_T|)."""
    from models.frames import to_rtn
    los = to_rtn(r_own, v_own, r_other - r_own)
    along = np.abs(los[..., 1])
    return np.arctan2(los[..., 0], along), np.arctan2(los[..., 2], along)


def relative_pointing_study(traj_a, traj_b, epoch, days=7.0, step=60.0, fit_kw=None):
    """TLEs fitted to both trajectories, SGP4 prediction of both over ``days``, pitch/yaw errors of
    the predicted line of sight against the numerical truth.

    The fits span 16 orbits (about a day) by default: at 300 km a six-orbit fit leaves B* to absorb
    along-track model differences, and although the common errors still cancel in the line of sight
    (pitch 0.51 mrad max), the individual positions drift by thousands of kilometres in a week; one
    day of data pins B* down (positions within ~20 km, as the paper reports, pitch 0.12 mrad max).

    Returns dict with times, pitch/yaw errors [rad], their maxima and RMS, and the two fits.
    """
    from models.tle import SGP4

    from .tlefit import fit_trajectory
    kw = {"orbits": 16.0}
    kw.update(fit_kw or {})
    fa = fit_trajectory(traj_a, epoch, **kw)
    fb = fit_trajectory(traj_b, epoch, **kw)
    t = np.arange(0.0, days * 86400.0 + 1e-6, step)
    (ra, rb), (va, _vb) = (lambda rv: ((rv[0][0], rv[0][1]), (rv[1][0], rv[1][1])))(SGP4([fa.tle, fb.tle]).gcrf(epoch + t))
    xa, xb = traj_a.state(t), traj_b.state(t)
    p_true, y_true = line_of_sight_angles(xa[:, :3], xa[:, 3:], xb[:, :3])
    p_tle, y_tle = line_of_sight_angles(ra, va, rb)
    dp, dy = p_tle - p_true, y_tle - y_true
    return {"t": t, "pitch_error": dp, "yaw_error": dy,
            "pitch_max": float(np.abs(dp).max()), "yaw_max": float(np.abs(dy).max()),
            "pitch_rms": float(np.sqrt(np.mean(dp ** 2))), "yaw_rms": float(np.sqrt(np.mean(dy ** 2))),
            "position_error_max_m": float(max(np.linalg.norm(ra - xa[:, :3], axis=1).max(),
                                              np.linalg.norm(rb - xb[:, :3], axis=1).max())),
            "fits": (fa, fb)}
