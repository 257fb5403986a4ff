"""Named constant sets.

All values SI.  A :class:`EarthConstants` bundles the values a study must use
consistently (GM and reference radius of its gravity field, rotation rate,
flattening); pick one with :func:`earth_constants`.

>>> from models.constants import earth_constants
>>> earth_constants("GGM05S").gm
398600441500000.0
"""
from dataclasses import dataclass

C_LIGHT = 299_792_458.0            #: speed of light [m/s]
GM_EARTH = 3.986004415e14          #: Earth's GM of the toolkit's default fields (GGM05S, EGM2008, JGM3) [m^3/s^2]
GM_EARTH_IERS = 3.986004418e14     #: Earth's GM of the IERS Conventions and WGS-84 [m^3/s^2]
AU = 149_597_870_700.0             #: astronomical unit [m]
GM_SUN = 1.32712440018e20          #: [m^3/s^2] (DE421-consistent)
GM_MOON = 4.9028e12                #: [m^3/s^2]
R_SUN = 6.96e8                     #: solar radius [m] (shadow model)
R_MOON = 1.738e6                   #: [m]
SOLAR_PRESSURE_1AU = 4.56e-6       #: solar radiation pressure at 1 AU [N/m^2]
OMEGA_EARTH = 7.292115e-5          #: IERS nominal mean Earth rotation rate [rad/s]
OMEGA_ERA = 7.292115146706979e-5   #: rate of the Earth rotation angle (IAU 2000, 1.00273781191135448 rev/UT1 day) [rad/s]
G0 = 9.80665                       #: standard gravity (Isp conversion) [m/s^2]
SECONDS_PER_DAY = 86400.0
J2000_JD = 2451545.0


@dataclass(frozen=True)
class EarthConstants:
    """Constants of one Earth model: the GM and radius go with a gravity field."""
    name: str
    gm: float            #: [m^3/s^2]
    radius: float        #: reference (equatorial) radius [m]
    omega: float         #: rotation rate [rad/s]
    flattening: float = 1.0 / 298.257223563
    gha0_deg: float | None = None   #: Greenwich hour angle at the study epoch, if the study fixes one


_SETS = {
    "WGS84": EarthConstants("WGS84", GM_EARTH_IERS, 6378137.0, 7.292115e-5),
    "GGM05S": EarthConstants("GGM05S", GM_EARTH, 6378136.3, 7.292115e-5),
    "EGM2008": EarthConstants("EGM2008", GM_EARTH, 6378136.3, 7.292115e-5),
    "JGM3": EarthConstants("JGM3", GM_EARTH, 6378136.3, 7.292115e-5),
    # GRM study (Antreasian 1988), Table 2.4: OSU86F true orbits
    "GRM_TRUE": EarthConstants("GRM_TRUE", 3.986004404e14, 6378137.0, 7.2921158553066e-5,
                               gha0_deg=100.3399460),
    # Table 2.5: GEM10B nominal orbits
    "GRM_NOMINAL": EarthConstants("GRM_NOMINAL", 3.9860064e14, 6378145.0, 7.2921158553066e-5,
                                  gha0_deg=100.3399460),
    # Table 4.2: drag-free study (OSU86F 5x5)
    "GRM_DRAGFREE": EarthConstants("GRM_DRAGFREE", 3.9860044e14, 6378137.0, 7.29211611e-5),
}


def constant_sets() -> tuple:
    """The names of the constant sets :func:`earth_constants` knows."""
    return tuple(_SETS)


def earth_constants(name: str) -> EarthConstants:
    """Return a named constant set (case-insensitive): WGS84, GGM05S, EGM2008, JGM3,
    GRM_TRUE, GRM_NOMINAL, GRM_DRAGFREE."""
    try:
        return _SETS[name.upper()]
    except KeyError:
        raise KeyError(f"unknown constant set {name!r}; known: {', '.join(_SETS)}") from None
