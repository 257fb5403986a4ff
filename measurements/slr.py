"""SLR stations (shipped ILRS table), two-way range with light time, Marini-Murray troposphere."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.files import DATA_DIR
from models.frames import geodetic_from_itrf

STATIONS_FILE = DATA_DIR / "slr" / "stations.csv"


@dataclass(frozen=True)
class Station:
    code: str
    name: str
    r_itrf: np.ndarray
    lat: float
    lon: float
    height: float

    def up(self):
        return np.array([math.cos(self.lat) * math.cos(self.lon), math.cos(self.lat) * math.sin(self.lon),
                         math.sin(self.lat)])


def load_stations(path=STATIONS_FILE) -> dict[str, Station]:
    out = {}
    with open(path) as fh:
        header = None
        for lineno, line in enumerate(fh, 1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            parts = s.split(",")
            if header is None:
                header = parts
                if header[:5] != ["code", "name", "x_m", "y_m", "z_m"]:
                    raise ValueError(f"{path}:{lineno}: expected columns code,name,x_m,y_m,z_m")
                continue
            try:
                r = np.array([float(parts[2]), float(parts[3]), float(parts[4])])
            except (ValueError, IndexError):
                raise ValueError(f"{path}:{lineno}: bad station line {s!r}") from None
            lat, lon, h = geodetic_from_itrf(r)
            out[parts[0]] = Station(parts[0], parts[1], r, float(lat), float(lon), float(h))
    return out


def station(code: str, stations=None) -> Station:
    st = stations if stations is not None else load_stations()
    try:
        return st[str(code)]
    except KeyError:
        raise KeyError(f"unknown SLR station {code!r}; known: "
                       + ", ".join(f"{k} ({v.name})" for k, v in st.items())) from None


def marini_murray(elevation, lat, height_m, wavelength_um=0.532, pressure_mbar=None, temperature_k=None,
                  humidity=0.5):
    """Marini-Murray (1973) one-way tropospheric range correction [m] for laser ranging.

    Standard meteorology when not given: pressure and temperature from the station
    height (standard atmosphere), 50 % relative humidity.
    """
    h_km = height_m / 1e3
    P = 1013.25 * (1 - 2.26e-5 * height_m) ** 5.225 if pressure_mbar is None else pressure_mbar
    T = 288.15 - 0.0065 * height_m if temperature_k is None else temperature_k
    e0 = humidity * 6.11 * 10 ** (7.5 * (T - 273.15) / (237.3 + (T - 273.15)))
    K = 1.163 - 0.00968 * np.cos(2 * lat) - 0.00104 * T + 0.00001435 * P
    A = 0.002357 * P + 0.000141 * e0
    B = 1.084e-8 * P * T * K + 4.734e-8 * (P ** 2 / T) * (2.0 / (3.0 - 1.0 / K))
    f_lambda = 0.9650 + 0.0164 / wavelength_um ** 2 + 0.000228 / wavelength_um ** 4
    f_site = 1 - 0.0026 * np.cos(2 * lat) - 0.00031 * h_km
    se = np.sin(elevation)
    return f_lambda / f_site * (A + B) / (se + (B / (A + B)) / (se + 0.01))
