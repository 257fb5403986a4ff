"""ILRS file formats: CRD laser ranging data (v1 and v2), SINEX station coordinates and
eccentricities, CPF predictions.

Every reader names the file and line of what it cannot accept (:class:`IlrsFormatError`).

- :func:`read_crd`: sessions (``h1``-``h4`` headers, upper- or lower-case record ids), their
  configuration records (``c0``-``c3``, ``60``), normal points (``11``) and full-rate ranges (``10``),
  meteorological (``20``), calibration (``40``) and statistics (``50``) records.  Epochs are the
  seconds of day counted from the session's ``h4`` start date (a pass across midnight moves to the
  next day), in UTC;
- :func:`read_sinex`: ``SITE/ID``, ``SOLUTION/EPOCHS``, ``SOLUTION/ESTIMATE`` (positions STAX/Y/Z,
  velocities VELX/Y/Z) and ``SITE/ECCENTRICITY`` (UNE); :meth:`Stations.solution_at` picks the
  solution whose validity holds the epoch, :meth:`Stations.position_at` moves it by its velocity
  and adds the eccentricity;
- :func:`read_cpf`: record ``10`` Earth-fixed positions (MJD, seconds of day), interpolated by
  :meth:`Cpf.position_at`.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.time import Epoch

from .container import MeasurementError

__all__ = ["IlrsFormatError", "CrdSession", "CrdRange", "CrdMeteo", "CrdCalibration", "read_crd", "Stations",
           "SinexSolution", "read_sinex", "Cpf", "read_cpf", "EPOCH_EVENTS"]


class IlrsFormatError(MeasurementError):
    """A malformed ILRS file: the message names the file and the line."""


#: CRD epoch events of range records (what the time tag refers to)
EPOCH_EVENTS = {0: "ground receive time (two-way)", 1: "spacecraft bounce time (two-way)",
                2: "ground transmit time (two-way)", 3: "spacecraft receive time (one-way)",
                4: "spacecraft transmit time (one-way)", 5: "ground transmit and spacecraft receive (one-way)",
                6: "spacecraft transmit and ground receive (one-way)"}

# fields after the record id: (fewest, most) for CRD v1 and v2
_FIELDS = {
    1: {"h1": (6, 6), "h2": (5, 5), "h3": (6, 6), "h4": (21, 21), "c0": (3, 12), "c1": (8, 9), "c2": (11, 13),
        "c3": (6, 7), "10": (7, 8), "11": (11, 12), "20": (5, 5), "40": (14, 15), "50": (6, 6), "60": (3, 3)},
    2: {"h1": (6, 6), "h2": (6, 6), "h3": (6, 8), "h4": (21, 21), "c0": (3, 12), "c1": (8, 9), "c2": (11, 15),
        "c3": (6, 7), "10": (8, 9), "11": (12, 13), "20": (5, 5), "40": (15, 17), "50": (6, 6), "60": (3, 3)},
}
_IGNORED = {"h5", "h8", "h9", "c4", "c5", "c6", "c7", "12", "21", "30", "41", "42", "00"}


@dataclass
class CrdRange:
    """One range record: its epoch (UTC), two-way time of flight [s], and its record fields."""
    epoch: Epoch
    time_of_flight: float
    config: str
    epoch_event: int
    kind: str                        # "normal point" (11) or "full rate" (10)
    window_s: float = math.nan
    n_ranges: int = 1
    bin_rms_ps: float = math.nan
    return_rate: float = math.nan
    line: int = 0


@dataclass
class CrdMeteo:
    epoch: Epoch
    pressure_mbar: float
    temperature_k: float
    humidity_percent: float
    origin: int
    line: int = 0


@dataclass
class CrdCalibration:
    epoch: Epoch
    data_type: int
    config: str
    target_distance_m: float
    delay_ps: float
    shift_ps: float
    rms_ps: float
    line: int = 0


@dataclass
class CrdSession:
    """One ``h1`` ... ``h8`` block: a pass of one station on one target."""
    version: int
    station_name: str
    station_id: str                  # the CDP pad id, the key of SINEX SITE/ID
    system_number: int
    occupancy: int
    time_scale: int
    target_name: str
    ilrs_id: str
    norad: str
    data_type: int                   # 0 full rate, 1 normal points, 2 sampled engineering
    start: Epoch
    end: Epoch
    flags: dict
    range_type: int                  # 2: two-way
    configs: dict = field(default_factory=dict)        # system config id -> {"wavelength_nm", "components"}
    ranges: list = field(default_factory=list)
    meteo: list = field(default_factory=list)
    calibrations: list = field(default_factory=list)
    statistics: list = field(default_factory=list)
    line: int = 0

    def wavelength_nm(self, config: str) -> float:
        c = self.configs.get(config)
        if c is None:
            if len(self.configs) == 1:
                return next(iter(self.configs.values()))["wavelength_nm"]
            raise KeyError(config)
        return c["wavelength_nm"]


def _num(tok, path, lineno, what, integer=False, na_ok=False):
    if na_ok and tok.lower() in ("na", "nan", "-1.0e+30"):
        return math.nan
    try:
        v = int(tok) if integer else float(tok)
    except ValueError:
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not a number ({tok!r})") from None
    if not integer and not math.isfinite(v):
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not finite ({tok!r})")
    return v


def _date(tokens, path, lineno, what):
    y, mo, d, h, mi, s = (_num(t, path, lineno, what, integer=True) for t in tokens)
    if not (1960 <= y <= 2100 and 1 <= mo <= 12 and 1 <= d <= 31 and 0 <= h <= 23 and 0 <= mi <= 59 and 0 <= s <= 60):
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not a date ({' '.join(tokens)})")
    try:
        return Epoch(f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:{min(s, 59):02d}")
    except Exception:                                      # noqa: BLE001 - named below
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not a date ({' '.join(tokens)})") from None


def read_crd(path, stations=None) -> list[CrdSession]:
    """The sessions of a CRD file (v1 or v2).  ``stations``: the station ids a fit can use (a SINEX
    file's); a session of any other station is refused with its line."""
    path = Path(path)
    try:
        text = path.read_text(errors="strict")
    except UnicodeDecodeError as exc:
        raise IlrsFormatError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    known = set(str(s) for s in stations) if stations is not None else None
    sessions: list[CrdSession] = []
    version = None
    hdr: dict = {}
    cur: CrdSession | None = None
    day0 = None                                             # the session's start day (MJD, integer)
    last_sod = None
    day_shift = 0
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        tok = line.split()
        rid = tok[0].lower()
        f = tok[1:]
        if rid in _IGNORED or rid.startswith("9"):
            if rid == "h8":
                cur, hdr = None, {k: v for k, v in hdr.items() if k == "h1"}
            continue
        if rid == "h1":
            if len(f) < 2 or f[0].upper() != "CRD":
                raise IlrsFormatError(f"{path}:{lineno}: h1 must start with 'CRD' and the format version")
            version = _num(f[1], path, lineno, "the CRD format version", integer=True)
            if version not in _FIELDS:
                raise IlrsFormatError(f"{path}:{lineno}: CRD version {version} is not supported (1 or 2)")
            hdr = {}
            cur = None
        if version is None:
            raise IlrsFormatError(f"{path}:{lineno}: record '{tok[0]}' before the h1 header")
        spec = _FIELDS[version].get(rid)
        if spec is None:
            raise IlrsFormatError(f"{path}:{lineno}: unknown CRD record type '{tok[0]}'")
        lo, hi = spec
        if not lo <= len(f) <= hi:
            want = str(lo) if lo == hi else f"{lo}-{hi}"
            raise IlrsFormatError(f"{path}:{lineno}: record '{tok[0]}' has {len(f)} fields, CRD v{version} "
                                  f"expects {want}")
        if rid in ("h1", "h2", "h3"):
            hdr[rid] = (f, lineno)
            continue
        if rid == "h4":
            for need in ("h2", "h3"):
                if need not in hdr:
                    raise IlrsFormatError(f"{path}:{lineno}: h4 without a preceding {need} header")
            h2, h2_line = hdr["h2"]
            h3, _ = hdr["h3"]
            name, sid = h2[0], h2[1]                       # v1 and v2 alike
            _num(sid, path, h2_line, "the station id (CDP pad id)", integer=True)
            if known is not None and sid not in known:
                raise IlrsFormatError(f"{path}:{h2_line}: unknown station id {sid} ({name}): not in the station "
                                      f"coordinates")
            start = _date(f[1:7], path, lineno, "the session start")
            end = _date(f[7:13], path, lineno, "the session end")
            ints = [_num(x, path, lineno, "an h4 flag", integer=True) for x in f[13:21]]
            cur = CrdSession(
                version=version, station_name=name, station_id=sid,
                system_number=_num(h2[2], path, h2_line, "the system number", integer=True),
                occupancy=_num(h2[3], path, h2_line, "the occupancy number", integer=True),
                time_scale=_num(h2[4], path, h2_line, "the time scale", integer=True),
                target_name=h3[0], ilrs_id=h3[1], norad=h3[3],
                data_type=_num(f[0], path, lineno, "the data type", integer=True), start=start, end=end,
                flags={"data_release": ints[0], "troposphere_applied": bool(ints[1]), "com_applied": bool(ints[2]),
                       "amplitude_applied": bool(ints[3]), "station_delay_applied": bool(ints[4]),
                       "spacecraft_delay_applied": bool(ints[5]), "quality_alert": ints[7]},
                range_type=ints[6], line=lineno)
            if cur.time_scale not in (3, 4, 7):
                raise IlrsFormatError(f"{path}:{h2_line}: time scale {cur.time_scale} is not UTC (3, 4 or 7)")
            sessions.append(cur)
            day0 = int(math.floor(float(start.mjd("UTC"))))
            last_sod = None
            day_shift = 0
            continue
        if cur is None:
            raise IlrsFormatError(f"{path}:{lineno}: record '{tok[0]}' before its session's h4 header")
        if rid == "c0":
            cur.configs[f[2]] = {"wavelength_nm": _num(f[1], path, lineno, "the c0 wavelength"),
                                 "components": f[3:], "line": lineno}
            if not 200.0 <= cur.configs[f[2]]["wavelength_nm"] <= 20000.0:
                raise IlrsFormatError(f"{path}:{lineno}: c0 wavelength {f[1]} nm is not a laser wavelength")
            continue
        if rid in ("c1", "c2", "c3", "60"):
            continue
        if rid == "50":
            cur.statistics.append({"config": f[0], "rms_ps": _num(f[1], path, lineno, "the session RMS"),
                                   "line": lineno})
            continue
        sod = _num(f[0], path, lineno, "the seconds of day")
        if not -1.0 <= sod < 86401.0:
            raise IlrsFormatError(f"{path}:{lineno}: seconds of day {f[0]} outside 0..86400")
        if last_sod is None:
            start_sod = float(cur.start.seconds_of_day("UTC"))
            if sod < start_sod - 3600.0:                   # the first record after midnight
                day_shift = 1
        elif sod < last_sod - 43200.0:
            day_shift += 1
        last_sod = sod
        ep = Epoch.from_day_seconds(day0 + day_shift, sod, "UTC")
        if rid in ("10", "11"):
            tof = _num(f[1], path, lineno, "the time of flight")
            if not 0.0 < tof < 10.0:
                raise IlrsFormatError(f"{path}:{lineno}: time of flight {f[1]} s is not a range to a satellite")
            ev = _num(f[3], path, lineno, "the epoch event", integer=True)
            if ev not in EPOCH_EVENTS:
                raise IlrsFormatError(f"{path}:{lineno}: epoch event {ev} is not one of {sorted(EPOCH_EVENTS)}")
            if rid == "11":
                r = CrdRange(ep, tof, f[2], ev, "normal point", _num(f[4], path, lineno, "the window length"),
                             _num(f[5], path, lineno, "the number of ranges", integer=True),
                             _num(f[6], path, lineno, "the bin RMS", na_ok=True),
                             _num(f[10], path, lineno, "the return rate", na_ok=True), lineno)
            else:
                r = CrdRange(ep, tof, f[2], ev, "full rate", line=lineno)
            if cur.configs and r.config not in cur.configs and len(cur.configs) > 1:
                raise IlrsFormatError(f"{path}:{lineno}: system configuration {r.config!r} has no c0 record")
            cur.ranges.append(r)
        elif rid == "20":
            m = CrdMeteo(ep, _num(f[1], path, lineno, "the pressure"), _num(f[2], path, lineno, "the temperature"),
                         _num(f[3], path, lineno, "the humidity"), _num(f[4], path, lineno, "the origin", integer=True),
                         lineno)
            if not (500.0 <= m.pressure_mbar <= 1100.0 and 200.0 <= m.temperature_k <= 340.0
                    and 0.0 <= m.humidity_percent <= 100.0):
                raise IlrsFormatError(f"{path}:{lineno}: meteorological values out of range (pressure "
                                      f"{f[1]} mbar, temperature {f[2]} K, humidity {f[3]} %)")
            cur.meteo.append(m)
        elif rid == "40":
            cur.calibrations.append(CrdCalibration(
                ep, _num(f[1], path, lineno, "the calibration data type", integer=True), f[2],
                _num(f[5], path, lineno, "the target distance", na_ok=True),
                _num(f[6], path, lineno, "the system delay"), _num(f[7], path, lineno, "the delay shift", na_ok=True),
                _num(f[8], path, lineno, "the calibration RMS", na_ok=True), lineno))
    if version is None:
        raise IlrsFormatError(f"{path}: no CRD h1 header")
    return sessions


# ----------------------------------------------------------------------------------------------- SINEX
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
        """(up, north, east) [m] valid at the epoch, or zeros when the files give none."""
        for start, end, une in self.eccentricities.get(str(code), []):
            if (start is None or not epoch < start) and (end is None or not end < epoch):
                return np.array(une)
        return np.zeros(3)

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


def read_sinex(path, into: Stations | None = None) -> Stations:
    """SITE/ID, SOLUTION/EPOCHS, SOLUTION/ESTIMATE and SITE/ECCENTRICITY of a SINEX file, added to ``into``."""
    path = Path(path)
    st = into if into is not None else Stations()
    st.files.append(path.name)
    try:
        lines = path.read_text(errors="strict").splitlines()
    except UnicodeDecodeError as exc:
        raise IlrsFormatError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    if not lines or not lines[0].startswith("%=SNX"):
        raise IlrsFormatError(f"{path}:1: not a SINEX file (no %=SNX header line)")
    block = None
    block_line = 0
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
            st.sites.setdefault(code, {"name": line[21:43].strip(), "domes": line[9:18].strip(), "lon_deg": lon,
                                       "lat_deg": lat, "h_m": h, "line": lineno})
        elif block == "SOLUTION/EPOCHS":
            if len(tok) < 7:
                raise IlrsFormatError(f"{path}:{lineno}: SOLUTION/EPOCHS line has {len(tok)} fields, expected 7")
            sol = SinexSolution(tok[0], tok[1], tok[2], _sinex_epoch(tok[4], path, lineno),
                                _sinex_epoch(tok[5], path, lineno))
            st.solutions.setdefault(tok[0], []).append(sol)
        elif block == "SOLUTION/ESTIMATE":
            if len(tok) < 9:
                raise IlrsFormatError(f"{path}:{lineno}: SOLUTION/ESTIMATE line has {len(tok)} fields, expected 9")
            kind, code, pt, soln = tok[1], tok[2], tok[3], tok[4]
            if kind not in ("STAX", "STAY", "STAZ", "VELX", "VELY", "VELZ"):
                continue
            value = _num(tok[8], path, lineno, f"the {kind} estimate")
            sigma = _num(tok[9], path, lineno, f"the {kind} sigma") if len(tok) > 9 else math.nan
            unit = tok[6]
            if (kind.startswith("STA") and unit != "m") or (kind.startswith("VEL") and unit != "m/y"):
                raise IlrsFormatError(f"{path}:{lineno}: {kind} in unit {unit!r} (expected m or m/y)")
            e = estimates.setdefault((code, pt, soln), {"ref": _sinex_epoch(tok[5], path, lineno)})
            e[kind] = (value, sigma)
        elif block == "SITE/ECCENTRICITY":
            # fixed columns: the three offsets may run together
            if len(line) < 72:
                raise IlrsFormatError(f"{path}:{lineno}: SITE/ECCENTRICITY line too short ({len(line)} characters, "
                                      "expected 72)")
            if line[42:45] != "UNE":
                raise IlrsFormatError(f"{path}:{lineno}: eccentricity reference {line[42:45]!r} (only UNE is read)")
            une = tuple(_num(line[a:b].strip(), path, lineno, "an eccentricity") for a, b in ((46, 54), (55, 63), (64, 72)))
            if max(abs(x) for x in une) > 1e4:
                raise IlrsFormatError(f"{path}:{lineno}: eccentricity {une} m is not a survey offset")
            st.eccentricities.setdefault(line[1:5].strip(), []).append(
                (_sinex_epoch(line[16:28], path, lineno), _sinex_epoch(line[29:41], path, lineno), une))
    if block is not None:
        raise IlrsFormatError(f"{path}:{block_line}: block {block} is never closed")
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
        if all(k in e for k in ("VELX", "VELY", "VELZ")):
            sol.v = np.array([e[k][0] for k in ("VELX", "VELY", "VELZ")])
            sol.sigma_v = np.array([e[k][1] for k in ("VELX", "VELY", "VELZ")])
        sol.ref_epoch = e["ref"]
    return st


# ----------------------------------------------------------------------------------------------- CPF
@dataclass
class Cpf:
    """A CPF prediction: target, provider, and Earth-fixed positions at UTC epochs (seconds past ``epoch``)."""
    target: str
    provider: str
    ilrs_id: str
    epoch: Epoch
    t: np.ndarray
    r_itrf: np.ndarray
    step: float

    def position_at(self, t, order: int = 10) -> np.ndarray:
        """Lagrange interpolation (``order`` + 1 nodes around each time) of the positions; t in seconds
        past ``epoch`` (UTC), inside the prediction's span."""
        t = np.atleast_1d(np.asarray(t, float))
        if t.min() < self.t[0] - 1e-6 or t.max() > self.t[-1] + 1e-6:
            raise ValueError(f"CPF {self.target}: times outside the prediction ({self.t[0]:.0f} to {self.t[-1]:.0f} s)")
        n = self.t.size
        m = min(order + 1, n)
        out = np.empty((t.size, 3))
        for k, tk in enumerate(t):
            i = int(np.searchsorted(self.t, tk)) - m // 2
            i = min(max(i, 0), n - m)
            x = self.t[i:i + m]
            w = np.ones(m)
            for j in range(m):
                for q in range(m):
                    if q != j:
                        w[j] *= (tk - x[q]) / (x[j] - x[q])
            out[k] = w @ self.r_itrf[i:i + m]
        return out


def read_cpf(path) -> Cpf:
    """Record 10 positions of a CPF file (v1 or v2), with its H1/H2 headers."""
    path = Path(path)
    try:
        lines = path.read_text(errors="strict").splitlines()
    except UnicodeDecodeError as exc:
        raise IlrsFormatError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    target = provider = ilrs = None
    rows = []
    for lineno, raw in enumerate(lines, 1):
        tok = raw.split()
        if not tok:
            continue
        rid = tok[0].lower()
        if rid == "h1":
            if len(tok) < 10 or tok[1].upper() != "CPF":
                raise IlrsFormatError(f"{path}:{lineno}: H1 must read 'H1 CPF version source yyyy mm dd hh seq target'")
            provider, target = tok[3], tok[-1]
        elif rid == "h2":
            if len(tok) < 4:
                raise IlrsFormatError(f"{path}:{lineno}: H2 has {len(tok) - 1} fields")
            ilrs = tok[1]
        elif rid == "10":
            if target is None:
                raise IlrsFormatError(f"{path}:{lineno}: position record before the H1 header")
            if len(tok) < 8:
                raise IlrsFormatError(f"{path}:{lineno}: record 10 has {len(tok) - 1} fields, expected 7")
            mjd = _num(tok[2], path, lineno, "the MJD", integer=True)
            sod = _num(tok[3], path, lineno, "the seconds of day")
            xyz = [_num(v, path, lineno, "a position") for v in tok[5:8]]
            if not 6.4e6 < math.sqrt(sum(v * v for v in xyz)) < 5e8:
                raise IlrsFormatError(f"{path}:{lineno}: position {xyz} m is not an orbit")
            rows.append((mjd, sod, xyz, lineno))
        elif rid in ("99", "h9") or rid.startswith(("h", "20", "30", "40", "50", "60", "70")):
            continue
        else:
            raise IlrsFormatError(f"{path}:{lineno}: unknown CPF record type {tok[0]!r}")
    if not rows:
        raise IlrsFormatError(f"{path}: no CPF position records (10)")
    mjd0 = rows[0][0]
    epoch = Epoch.from_day_seconds(mjd0, 0.0, "UTC")
    t = np.array([(m - mjd0) * 86400.0 + s for m, s, _, _ in rows])
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise IlrsFormatError(f"{path}:{rows[bad[0] + 1][3]}: CPF times do not increase")
    steps = np.diff(t)
    return Cpf(target, provider, ilrs or "", epoch, t, np.array([r for _, _, r, _ in rows]),
               float(np.median(steps)) if steps.size else 0.0)
