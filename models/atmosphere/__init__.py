"""Atmospheric density models: exponential, Harris-Priester, NRLMSISE-00 / MSIS 2.1, Jacchia-Roberts.

Every model offers ``density(t, r_itrf, sun_gcrf=None, r_gcrf=None) -> kg/m^3``
with ``t`` seconds past the model's epoch; the compiled ones also hand the force
kernel their ``kernel_form()``.  Solar and geomagnetic activity comes from
:mod:`models.spaceweather`.

>>> import numpy as np
>>> from models.atmosphere import make_atmosphere
>>> from models.time import Epoch
>>> atm = make_atmosphere("exponential", Epoch("2004-09-29T00:00:00"))
>>> float(atm.density(0.0, np.array([6378137.0 + 400e3, 0.0, 0.0]))) > 1e-12
True
"""
from __future__ import annotations

from models.spaceweather import CelestrakSpaceWeather, FixedSpaceWeather, celestrak_space_weather
from models.time import Epoch

from .base import Atmosphere
from .exponential import ExponentialAtmosphere
from .harris_priester import HarrisPriester
from .jacchia import JacchiaRoberts
from .msis import MSIS, GriddedMSIS

__all__ = ["Atmosphere", "ExponentialAtmosphere", "HarrisPriester", "MSIS", "GriddedMSIS", "JacchiaRoberts",
           "make_atmosphere", "gridded_version", "FixedSpaceWeather", "CelestrakSpaceWeather", "celestrak_space_weather"]


#: the MSIS models' names (job files) and their versions (0: NRLMSISE-00)
_MSIS_VERSIONS = {"nrlmsise-00": 0, "nrlmsise00": 0, "msis00": 0, "msis2.1": 2.1, "msis21": 2.1, "msis": 2.1}


def gridded_version(kind: str):
    """The MSIS version of a gridded density model named ``kind`` (0: NRLMSISE-00, 2.1), else None."""
    kind = str(kind).lower().replace("_", "-")
    return _MSIS_VERSIONS.get(kind[:-len("-gridded")]) if kind.endswith("-gridded") else None


def make_atmosphere(kind: str, epoch: Epoch, **kw) -> Atmosphere:
    """The density model named ``kind`` (job files): exponential, harris-priester, jacchia-roberts,
    nrlmsise-00 or msis2.1, or nrlmsise-00-gridded / msis2.1-gridded (:class:`GriddedMSIS`, compiled;
    ``days``: the span it covers from the epoch, 3 by default)."""
    version = gridded_version(kind)
    if version is not None:
        return GriddedMSIS(epoch, kw.pop("days", 3.0), version=version, **kw)
    kind = kind.lower().replace("_", "-")
    if kind == "exponential":
        return ExponentialAtmosphere(**kw)
    if kind in ("harris-priester", "hp"):
        return HarrisPriester(**kw)
    if kind in _MSIS_VERSIONS:
        return MSIS(epoch, version=_MSIS_VERSIONS[kind], **kw)
    if kind in ("jacchia-roberts", "jacchia71", "jacchia-1971", "j71"):
        return JacchiaRoberts(epoch, **kw)
    raise ValueError(f"unknown atmosphere {kind!r}: use exponential, harris-priester, jacchia-roberts, "
                     "nrlmsise-00 or msis2.1 (either with -gridded)")
