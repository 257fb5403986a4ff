"""Corrections of real two-way laser ranges (IERS Conventions 2010 and the ILRS standards).

- :func:`mendes_pavlis_zenith` and :func:`fcul_a`: the tropospheric zenith delay of Mendes and
  Pavlis (2004) at the laser wavelength from pressure and water-vapour pressure (IERS 2010 §9.2.1,
  eqs. 9.3-9.6) and the FCULa mapping function of Mendes et al. (2002) from the temperature
  (eq. 9.9); :func:`mendes_pavlis` is the one-way slant delay from a CRD meteorological record;
- :func:`water_vapour_pressure`: from the relative humidity and temperature (Marini and Murray's
  form, as the ILRS analyses use);
- :func:`shapiro_delay`: the one-way relativistic range delay in the Earth's field (IERS 2010
  eq. 11.17 with gamma = 1);
- :func:`ground_track_axes`: the body axes of an Earth-observation satellite in yaw steering
  (nadir pointing, the x axis along the ground track), where its retroreflector offset is given;
- :func:`solid_tide_displacement`: the station displacement by the solid Earth tides of the Sun
  and Moon, IERS 2010 §7.1.1 step 1 (degree-2 and degree-3 nominal Love and Shida numbers, with
  the latitude dependence of h2 and l2), in the conventional tide-free system: the permanent
  part is included, so the displacement is added to SINEX (tide-free) coordinates as it is.
  Step 2 (the frequency-dependent corrections, below 13 mm) is not applied.

All lengths in metres, angles in radians, pressures in hPa, temperatures in kelvin; the
troposphere functions take arrays.
"""
from __future__ import annotations

import math

import numpy as np

from models.constants import C_LIGHT, GM_EARTH_IERS

__all__ = ["mendes_pavlis_zenith", "fcul_a", "mendes_pavlis", "water_vapour_pressure", "shapiro_delay",
           "solid_tide_displacement", "ground_track_axes", "LAGEOS_COM_OFFSET", "GM_EARTH", "GM_SUN", "GM_MOON"]

GM_EARTH = GM_EARTH_IERS            #: the IERS Conventions' values of the tide and Shapiro formulas
GM_SUN = 1.32712442099e20
GM_MOON = 4.902800066e12
R_EARTH = 6378136.6                 #: m, IERS 2010 Table 1.1
LAGEOS_COM_OFFSET = 0.251           #: m, retroreflectors to centre of mass (ILRS, LAGEOS-1 and -2)

# Mendes-Pavlis dispersion (IERS 2010 eqs. 9.5-9.6)
_K0, _K1, _K2, _K3 = 238.0185, 19990.975, 57.362, 579.55174
_W = (295.235, 2.6422, -0.032380, 0.004028)
# FCULa (IERS 2010 Table 9.1): a_i = a_i0 + a_i1 t_s[C] + a_i2 cos(phi) + a_i3 H[m]
_FCULA = ((12100.8e-7, 1729.5e-9, 319.1e-7, -1847.8e-11),
          (30496.5e-7, 234.6e-8, -103.5e-6, -185.6e-10),
          (6877.7e-5, 197.2e-7, -345.8e-5, 106.0e-9))


def _dispersion(wavelength_um, co2_ppm=375.0):
    s2 = (1.0 / wavelength_um) ** 2
    f_h = 1e-2 * (_K1 * (_K0 + s2) / (_K0 - s2) ** 2 + _K3 * (_K2 + s2) / (_K2 - s2) ** 2) * \
        (1.0 + 0.534e-6 * (co2_ppm - 450.0))
    f_nh = 0.003101 * (_W[0] + 3.0 * _W[1] * s2 + 5.0 * _W[2] * s2 ** 2 + 7.0 * _W[3] * s2 ** 3)
    return f_h, f_nh


def mendes_pavlis_zenith(lat, height_m, pressure_hpa, vapour_hpa, wavelength_um=0.532, co2_ppm=375.0):
    """(hydrostatic, non-hydrostatic) zenith delays [m] (IERS 2010 eqs. 9.3-9.6); ``height_m`` the
    station's height above the ellipsoid."""
    f_h, f_nh = _dispersion(wavelength_um, co2_ppm)
    f_s = 1.0 - 0.00266 * np.cos(2.0 * lat) - 0.00000028 * height_m
    zhd = 0.002416579 * f_h / f_s * pressure_hpa
    zwd = 1e-4 * (5.316 * f_nh - 3.759 * f_h) * vapour_hpa / f_s
    return zhd, zwd


def fcul_a(elevation, lat, height_m, temperature_k):
    """The FCULa mapping function (Mendes et al. 2002; IERS 2010 eq. 9.9)."""
    t_c = temperature_k - 273.15
    cl = np.cos(lat)
    a1, a2, a3 = (c[0] + c[1] * t_c + c[2] * cl + c[3] * height_m for c in _FCULA)
    se = np.sin(elevation)
    top = 1.0 + a1 / (1.0 + a2 / (1.0 + a3))
    return top / (se + a1 / (se + a2 / (se + a3)))


def water_vapour_pressure(humidity_percent, temperature_k):
    """Water-vapour pressure [hPa] from the relative humidity [%] and temperature."""
    t = temperature_k - 273.15
    return humidity_percent / 100.0 * 6.11 * 10.0 ** (7.5 * t / (237.3 + t))


def mendes_pavlis(elevation, lat, height_m, pressure_hpa, temperature_k, humidity_percent, wavelength_um=0.532):
    """One-way tropospheric delay [m] at the elevation: Mendes-Pavlis zenith delay times FCULa."""
    zhd, zwd = mendes_pavlis_zenith(lat, height_m, pressure_hpa,
                                    water_vapour_pressure(humidity_percent, temperature_k), wavelength_um)
    return (zhd + zwd) * fcul_a(elevation, lat, height_m, temperature_k)


def standard_meteo(height_m):
    """(pressure hPa, temperature K, humidity %) of the standard atmosphere at a station height, for
    passes without meteorological records."""
    return 1013.25 * (1.0 - 2.26e-5 * height_m) ** 5.225, 288.15 - 0.0065 * height_m, 50.0


def shapiro_delay(r_station, r_satellite, gm=GM_EARTH):
    """One-way relativistic range delay [m] in the Earth's field: (2 GM / c^2) ln((r1 + r2 + rho) / (r1 + r2 - rho))."""
    r1 = float(np.linalg.norm(r_station))
    r2 = float(np.linalg.norm(r_satellite))
    rho = float(np.linalg.norm(np.asarray(r_satellite) - np.asarray(r_station)))
    return 2.0 * gm / C_LIGHT ** 2 * math.log((r1 + r2 + rho) / (r1 + r2 - rho))


def solid_tide_displacement(r_station, r_sun, r_moon):
    """Station displacement [m] (same frame as the inputs, Earth-fixed) by the solid Earth tides of the
    Sun and Moon: IERS 2010 eq. 7.5 (degree 2, with h2 and l2 depending on the latitude) and eq. 7.6
    (degree 3), tide-free convention (the permanent tide included)."""
    r = np.asarray(r_station, float)
    rn = float(np.linalg.norm(r))
    u = r / rn
    sphi2 = u[2] ** 2                                      # sin^2 of the geocentric latitude
    p2 = 0.5 * (3.0 * sphi2 - 1.0)
    h2 = 0.6078 - 0.0006 * p2
    l2 = 0.0847 + 0.0002 * p2
    h3, l3 = 0.292, 0.015
    out = np.zeros(3)
    for body, gm in ((r_sun, GM_SUN), (r_moon, GM_MOON)):
        b = np.asarray(body, float)
        bn = float(np.linalg.norm(b))
        e = b / bn
        c = float(e @ u)
        f2 = gm / GM_EARTH * R_EARTH ** 4 / bn ** 3
        out += f2 * (h2 * u * (1.5 * c * c - 0.5) + 3.0 * l2 * c * (e - c * u))
        f3 = gm / GM_EARTH * R_EARTH ** 5 / bn ** 4
        out += f3 * (h3 * u * (2.5 * c ** 3 - 1.5 * c) + l3 * (7.5 * c * c - 1.5) * (e - c * u))
    return out


def ground_track_axes(r, v, omega):
    """Body axes (ex, ey, ez), each (N,3) in the frame of r, v (GCRF), of a nadir-pointing satellite
    in yaw steering: z to the Earth's centre, x along the velocity over the rotating Earth (the
    ground track; ``omega`` the Earth's rate about the frame's z axis) projected on the local
    horizontal, y = z x x.  The yaw steering turns x by up to about 4 deg from the inertial
    velocity at the equator of a low polar orbit, and not at all at the poles."""
    r = np.atleast_2d(r)
    v = np.atleast_2d(v)
    ez = -r / np.linalg.norm(r, axis=1, keepdims=True)
    v_ground = v - np.cross(np.array([0.0, 0.0, omega]), r)
    along = v_ground - ez * np.einsum("ij,ij->i", v_ground, ez)[:, None]
    ex = along / np.linalg.norm(along, axis=1, keepdims=True)
    return ex, np.cross(ez, ex), ez
