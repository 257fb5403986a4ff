"""SINEX station coordinates and eccentricities: ``SITE/ID``, ``SOLUTION/EPOCHS``, ``SOLUTION/ESTIMATE``
(positions STAX/Y/Z, velocities VELX/Y/Z) and ``SITE/ECCENTRICITY`` (UNE).

:meth:`Stations.solution_at` picks the solution whose validity holds the epoch,
:meth:`Stations.position_at` moves it by its velocity and adds the eccentricity.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from models.time import Epoch

from .ilrs_base import IlrsFormatError, number, read_lines

__all__ = ["Stations", "SinexSolution", "read_sinex", "MAX_STATION_SPEED"]

#: the fastest a station moves (plate motion and post-seismic drift are centimetres to decimetres a year)
MAX_STATION_SPEED = 1.0


def _sinex_epoch(tok, path, lineno):
    """YY:DOY:SSSSS -> Epoch (None for 00:000:00000, 'no limit')."""
    parts = tok.split(":")
    if len(parts) != 3:
        raise IlrsFormatError(f"{path}:{lineno}: {tok!r} is not a SINEX epoch YY:DOY:SSSSS")
    try:
        yy, doy, sec = int(parts[0]), int(parts[1]), int(parts[2])
    except ValueError:
        raise IlrsFormatError(f"{path}:{lineno}: {tok!r} is not a SINEX epoch YY:DOY:SSSSS") from None
    if yy == 0 and doy == 0 and sec == 0:
        return None
    if not (0 <= yy <= 99 and 0 <= doy <= 366 and 0 <= sec <= 86400):
        raise IlrsFormatError(f"{path}:{lineno}: {tok!r} is not a SINEX epoch YY:DOY:SSSSS")
    year = 2000 + yy if yy <= 50 else 1900 + yy
    with warnings.catch_warnings():                   # far-future validity ends (2030): no leap-second table yet
        warnings.simplefilter("ignore")
        jan1 = Epoch(f"{year:04d}-01-01T00:00:00")
        return Epoch.from_day_seconds(int(round(float(jan1.mjd("UTC")))) + max(doy, 1) - 1, float(sec), "UTC")


@dataclass
class SinexSolution:
    code: str
    point: str
    soln: str
    start: Epoch | None
    end: Epoch | None
    ref_epoch: Epoch | None = None
    r: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))      # m, ITRF at ref_epoch
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))            # m/yr
    sigma_r: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    sigma_v: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))

    def holds(self, epoch: Epoch) -> bool:
        return (self.start is None or not epoch < self.start) and (self.end is None or not self.end < epoch)


@dataclass
class Stations:
    """Station coordinates and eccentricities from SINEX files."""
    sites: dict = field(default_factory=dict)              # code -> {"name", "domes", "lon", "lat", "h"}
    solutions: dict = field(default_factory=dict)          # code -> [SinexSolution]
    eccentricities: dict = field(default_factory=dict)     # code -> [(start, end, (up, north, east))]
    files: list = field(default_factory=list)
    eccentricity_files: list = field(default_factory=list)    # the files with a SITE/ECCENTRICITY block

    def solution_at(self, code, epoch: Epoch) -> SinexSolution:
        code = str(code)
        sols = [s for s in self.solutions.get(code, []) if np.all(np.isfinite(s.r))]
        if not sols:
            raise IlrsFormatError(f"station {code}: no position in the SINEX files ({', '.join(map(str, self.files))})")
        valid = [s for s in sols if s.holds(epoch)]
        if not valid:
            spans = "; ".join(f"solution {s.soln}: {s.start.iso('UTC', 0) if s.start is not None else 'open'} to "
                              f"{s.end.iso('UTC', 0) if s.end is not None else 'open'}" for s in sols)
            raise IlrsFormatError(f"station {code}: no SINEX solution valid at {epoch.iso('UTC', 0)} ({spans})")
        return valid[-1]

    def eccentricity_at(self, code, epoch: Epoch):
        """(up, north, east) [m] valid at the epoch; zeros when no eccentricity file was read (the
        coordinates are then the optical reference point's).  A station the eccentricity files do
        not cover at the epoch is refused: an eccentricity is metres, never zero by default."""
        for start, end, une in self.eccentricities.get(str(code), []):
            if (start is None or not epoch < start) and (end is None or not end < epoch):
                return np.array(une)
        if not self.eccentricity_files:
            return np.zeros(3)
        when = "" if str(code) not in self.eccentricities else f" valid at {epoch.iso('UTC', 0)}"
        raise IlrsFormatError(f"station {code}: no eccentricity{when} in {', '.join(self.eccentricity_files)}")

    def position_at(self, code, epoch: Epoch, eccentricity: bool = True) -> np.ndarray:
        """ITRF position [m] of the station's reference point moved by its velocity to the epoch, plus its
        UNE eccentricity (the optical reference point) on the local ellipsoidal frame."""
        s = self.solution_at(code, epoch)
        years = (epoch - s.ref_epoch) / (365.25 * 86400.0) if s.ref_epoch is not None else 0.0
        r = s.r + s.v * years
        if eccentricity:
            up, north, east = self.eccentricity_at(code, epoch)
            from models.frames import geodetic_from_itrf
            lat, lon, _ = geodetic_from_itrf(r)
            sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
            e_up = np.array([cl * co, cl * so, sl])
            e_n = np.array([-sl * co, -sl * so, cl])
            e_e = np.array([-so, co, 0.0])
            r = r + up * e_up + north * e_n + east * e_e
        return r


@lru_cache(maxsize=1)
def _station_names() -> dict:
    """code -> full ILRS name, from ``data/slr/station_names.csv`` (read once)."""
    from models.files import DATA_DIR
    table = DATA_DIR / "slr" / "station_names.csv"
    if not table.exists():
        return {}
    rows = (ln.split(",", 1) for ln in table.read_text().splitlines() if ln and not ln.startswith(("#", "code,")))
    return {c.strip(): name.strip() for c, name in rows}


def station_name(code: str, described: str = "") -> str:
    """The station's name: from ``data/slr/station_names.csv`` (full ILRS names), else the SINEX
    description as the file gives it."""
    return _station_names().get(code, described)


def _site_id(st, line, path, lineno):
    if len(line) < 75:
        raise IlrsFormatError(f"{path}:{lineno}: SITE/ID line too short ({len(line)} characters)")
    code = line[1:5].strip()
    try:
        lon = float(line[44:47]) + float(line[48:50]) / 60 + float(line[51:55]) / 3600
        lat_d = line[56:59]
        lat = abs(float(lat_d)) + abs(float(line[59:62].replace("-", " "))) / 60 + \
            abs(float(line[62:67].replace("-", " "))) / 3600
        lat = -lat if "-" in line[56:67] else lat
        h = float(line[68:75])
    except ValueError:
        raise IlrsFormatError(f"{path}:{lineno}: SITE/ID coordinates are not numbers") from None
    st.sites.setdefault(code, {"name": station_name(code, line[21:43].strip()), "domes": line[9:18].strip(), "lon_deg": lon,
                               "lat_deg": lat, "h_m": h, "line": lineno})


def _estimate(estimates, tok, path, lineno):
    if len(tok) < 9:
        raise IlrsFormatError(f"{path}:{lineno}: SOLUTION/ESTIMATE line has {len(tok)} fields, expected 9")
    kind, code, pt, soln = tok[1], tok[2], tok[3], tok[4]
    if kind not in ("STAX", "STAY", "STAZ", "VELX", "VELY", "VELZ"):
        return
    value = number(tok[8], path, lineno, f"the {kind} estimate")
    sigma = number(tok[9], path, lineno, f"the {kind} sigma") if len(tok) > 9 else math.nan
    unit = tok[6]
    if (kind.startswith("STA") and unit != "m") or (kind.startswith("VEL") and unit != "m/y"):
        raise IlrsFormatError(f"{path}:{lineno}: {kind} in unit {unit!r} (expected m or m/y)")
    e = estimates.setdefault((code, pt, soln), {"ref": _sinex_epoch(tok[5], path, lineno)})
    if kind in e:
        raise IlrsFormatError(f"{path}:{lineno}: {kind} of station {code} solution {soln} repeats the estimate of "
                              f"line {e[kind][2]}")
    e[kind] = (value, sigma, lineno)


def _eccentricity(st, line, path, lineno):
    # fixed columns: the three offsets may run together
    if len(line) < 72:
        raise IlrsFormatError(f"{path}:{lineno}: SITE/ECCENTRICITY line too short ({len(line)} characters, "
                              "expected 72)")
    if line[42:45] != "UNE":
        raise IlrsFormatError(f"{path}:{lineno}: eccentricity reference {line[42:45]!r} (only UNE is read)")
    une = tuple(number(line[a:b].strip(), path, lineno, "an eccentricity") for a, b in ((46, 54), (55, 63), (64, 72)))
    if max(abs(x) for x in une) > 1e4:
        raise IlrsFormatError(f"{path}:{lineno}: eccentricity {une} m is not a survey offset")
    st.eccentricities.setdefault(line[1:5].strip(), []).append(
        (_sinex_epoch(line[16:28], path, lineno), _sinex_epoch(line[29:41], path, lineno), une))


#: how far a station's estimated position may lie from the location its SITE/ID line gives: those
#: are rounded, and some are sloppy (one of SLRF2014's is 198 km off), but coordinates swapped or
#: given in the wrong order move a station across a continent
MAX_SITE_DISTANCE = 300e3


def _near_site(site, sol, line, path):
    """Refuse a solution whose position is far from its site's SITE/ID location (same file)."""
    if site is None:
        return
    from models.frames import geodetic_from_itrf
    lat, lon, _ = geodetic_from_itrf(sol.r)
    lat_s, lon_s = math.radians(site["lat_deg"]), math.radians(site["lon_deg"])
    cos_d = math.sin(lat) * math.sin(lat_s) + math.cos(lat) * math.cos(lat_s) * math.cos(lon - lon_s)
    d = 6371e3 * math.acos(max(-1.0, min(1.0, cos_d)))
    if d > MAX_SITE_DISTANCE:
        raise IlrsFormatError(f"{path}:{line}: station {sol.code} solution {sol.soln}: the position lies {d / 1e3:.0f} km "
                              f"from the location of its SITE/ID line {site['line']} (longitude {site['lon_deg']:.2f}, "
                              f"latitude {site['lat_deg']:.2f} deg): X, Y, Z swapped or wrong?")


def _solutions(st, estimates, path):
    """The positions and velocities of the estimates into their stations' solutions."""
    for (code, pt, soln), e in estimates.items():
        sols = st.solutions.setdefault(code, [])
        sol = next((s for s in sols if s.point == pt and s.soln == soln), None)
        if sol is None:
            sol = SinexSolution(code, pt, soln, None, None)
            sols.append(sol)
        if all(k in e for k in ("STAX", "STAY", "STAZ")):
            sol.r = np.array([e[k][0] for k in ("STAX", "STAY", "STAZ")])
            sol.sigma_r = np.array([e[k][1] for k in ("STAX", "STAY", "STAZ")])
            if not 6.3e6 < np.linalg.norm(sol.r) < 6.4e6:
                raise IlrsFormatError(f"{path}: station {code} solution {soln}: |r| = {np.linalg.norm(sol.r):.0f} m "
                                      "is not on the Earth's surface")
            _near_site(st.sites.get(code), sol, e["STAX"][2], path)
        if all(k in e for k in ("VELX", "VELY", "VELZ")):
            sol.v = np.array([e[k][0] for k in ("VELX", "VELY", "VELZ")])
            sol.sigma_v = np.array([e[k][1] for k in ("VELX", "VELY", "VELZ")])
            if np.linalg.norm(sol.v) > MAX_STATION_SPEED:
                raise IlrsFormatError(f"{path}:{e['VELX'][2]}: station {code} solution {soln}: velocity "
                                      f"|v| = {np.linalg.norm(sol.v):.3g} m/y is not a station's motion (at most "
                                      f"{MAX_STATION_SPEED:g} m/y; SINEX velocities are in m/y)")
        sol.ref_epoch = e["ref"]


def read_sinex(path, into: Stations | None = None) -> Stations:
    """SITE/ID, SOLUTION/EPOCHS, SOLUTION/ESTIMATE and SITE/ECCENTRICITY of a SINEX file, added to ``into``."""
    path = Path(path)
    st = into if into is not None else Stations()
    st.files.append(path.name)
    lines = read_lines(path)
    if not lines or not lines[0].startswith("%=SNX"):
        raise IlrsFormatError(f"{path}:1: not a SINEX file (no %=SNX header line)")
    block, block_line = None, 0
    estimates: dict = {}
    for lineno, line in enumerate(lines, 1):
        if line.startswith("%ENDSNX"):
            break
        if line.startswith("+"):
            if block is not None:
                raise IlrsFormatError(f"{path}:{lineno}: block {line.strip()} opens inside {block} "
                                      f"(opened on line {block_line})")
            block, block_line = line[1:].strip(), lineno
            continue
        if line.startswith("-"):
            if block is None or line[1:].strip() != block:
                raise IlrsFormatError(f"{path}:{lineno}: {line.strip()} closes a block that is not open")
            block = None
            continue
        if line.startswith("*") or not line.strip() or block is None:
            continue
        tok = line.split()
        if block == "SITE/ID":
            _site_id(st, line, path, lineno)
        elif block == "SOLUTION/EPOCHS":
            if len(tok) < 7:
                raise IlrsFormatError(f"{path}:{lineno}: SOLUTION/EPOCHS line has {len(tok)} fields, expected 7")
            sol = SinexSolution(tok[0], tok[1], tok[2], _sinex_epoch(tok[4], path, lineno),
                                _sinex_epoch(tok[5], path, lineno))
            st.solutions.setdefault(tok[0], []).append(sol)
        elif block == "SOLUTION/ESTIMATE":
            _estimate(estimates, tok, path, lineno)
        elif block == "SITE/ECCENTRICITY":
            _eccentricity(st, line, path, lineno)
            if path.name not in st.eccentricity_files:
                st.eccentricity_files.append(path.name)
    if block is not None:
        raise IlrsFormatError(f"{path}:{block_line}: block {block} is never closed")
    _solutions(st, estimates, path)
    return st
