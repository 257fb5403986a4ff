"""ILRS CRD laser ranging data (v1 and v2): sessions, configurations, ranges, meteorology, calibrations.

:func:`read_crd` reads sessions (``h1``-``h4`` headers, upper- or lower-case record ids), their
configuration records (``c0``-``c3``, ``60``), normal points (``11``) and full-rate ranges (``10``),
meteorological (``20``), calibration (``40``) and statistics (``50``) records.  Epochs are the
seconds of day counted from the session's ``h4`` start date (a pass across midnight moves to the
next day), in UTC.  Every record the reader cannot accept is refused naming the file and line.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from models.files import InputWarning
from models.time import Epoch

from .ilrs_base import IlrsFormatError, calendar_date, number, read_lines

__all__ = ["CrdSession", "CrdRange", "CrdMeteo", "CrdCalibration", "read_crd", "EPOCH_EVENTS"]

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
#: how far outside its session's h4 span a range may lie (stations round the span's ends)
SESSION_MARGIN_S = 3600.0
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


class _CrdReader:
    """The state of a CRD file being read: the version, the headers of the session being opened, the
    current session and its day (a pass across midnight moves on a day)."""

    def __init__(self, path, stations):
        self.path = path
        self.known = set(str(s) for s in stations) if stations is not None else None
        self.sessions: list[CrdSession] = []
        self.version = None
        self.hdr: dict = {}
        self.cur: CrdSession | None = None
        self.day0 = None                                     # the session's start day (MJD, integer)
        self.last_sod = None
        self.day_shift = 0
        self.last_range = None                               # (epoch, line) of the session's last range
        self.closed = True                                   # the last session ended with its h8 record
        self.ended = False                                   # an h9 record was read

    def num(self, tok, lineno, what, **kw):
        return number(tok, self.path, lineno, what, **kw)

    def record(self, lineno, tok):
        rid, f = tok[0].lower(), tok[1:]
        if rid in _IGNORED or rid.startswith("9"):
            if rid == "h8":
                self.cur, self.hdr = None, {k: v for k, v in self.hdr.items() if k == "h1"}
                self.closed = True
            elif rid == "h9":
                self.ended = True
            return
        if rid == "h1":
            if len(f) < 2 or f[0].upper() != "CRD":
                raise IlrsFormatError(f"{self.path}:{lineno}: h1 must start with 'CRD' and the format version")
            self.version = self.num(f[1], lineno, "the CRD format version", integer=True)
            if self.version not in _FIELDS:
                raise IlrsFormatError(f"{self.path}:{lineno}: CRD version {self.version} is not supported (1 or 2)")
            self.hdr, self.cur = {}, None
        self._check_fields(lineno, tok, rid, f)
        if rid in ("h1", "h2", "h3"):
            self.hdr[rid] = (f, lineno)
        elif rid == "h4":
            self.session(lineno, f)
        elif self.cur is None:
            raise IlrsFormatError(f"{self.path}:{lineno}: record '{tok[0]}' before its session's h4 header")
        elif rid == "c0":
            self.cur.configs[f[2]] = {"wavelength_nm": self.num(f[1], lineno, "the c0 wavelength"),
                                      "components": f[3:], "line": lineno}
            if not 200.0 <= self.cur.configs[f[2]]["wavelength_nm"] <= 20000.0:
                raise IlrsFormatError(f"{self.path}:{lineno}: c0 wavelength {f[1]} nm is not a laser wavelength")
        elif rid == "50":
            self.cur.statistics.append({"config": f[0], "rms_ps": self.num(f[1], lineno, "the session RMS"),
                                        "line": lineno})
        elif rid not in ("c1", "c2", "c3", "60"):
            self.data(lineno, rid, f)

    def _check_fields(self, lineno, tok, rid, f):
        if self.version is None:
            raise IlrsFormatError(f"{self.path}:{lineno}: record '{tok[0]}' before the h1 header")
        spec = _FIELDS[self.version].get(rid)
        if spec is None:
            raise IlrsFormatError(f"{self.path}:{lineno}: unknown CRD record type '{tok[0]}'")
        lo, hi = spec
        if not lo <= len(f) <= hi:
            want = str(lo) if lo == hi else f"{lo}-{hi}"
            raise IlrsFormatError(f"{self.path}:{lineno}: record '{tok[0]}' has {len(f)} fields, CRD "
                                  f"v{self.version} expects {want}")

    def session(self, lineno, f):
        """An ``h4`` header opens a session with the h2 (station) and h3 (target) headers before it."""
        path = self.path
        for need in ("h2", "h3"):
            if need not in self.hdr:
                raise IlrsFormatError(f"{path}:{lineno}: h4 without a preceding {need} header")
        h2, h2_line = self.hdr["h2"]
        h3, _ = self.hdr["h3"]
        name, sid = h2[0], h2[1]                       # v1 and v2 alike
        self.num(sid, h2_line, "the station id (CDP pad id)", integer=True)
        if self.known is not None and sid not in self.known:
            raise IlrsFormatError(f"{path}:{h2_line}: unknown station id {sid} ({name}): not in the station "
                                  f"coordinates")
        start = calendar_date(f[1:7], path, lineno, "the session start")
        end = calendar_date(f[7:13], path, lineno, "the session end")
        ints = [self.num(x, lineno, "an h4 flag", integer=True) for x in f[13:21]]
        cur = CrdSession(
            version=self.version, station_name=name, station_id=sid,
            system_number=self.num(h2[2], h2_line, "the system number", integer=True),
            occupancy=self.num(h2[3], h2_line, "the occupancy number", integer=True),
            time_scale=self.num(h2[4], h2_line, "the time scale", integer=True),
            target_name=h3[0], ilrs_id=h3[1], norad=h3[3],
            data_type=self.num(f[0], lineno, "the data type", integer=True), start=start, end=end,
            flags={"data_release": ints[0], "troposphere_applied": bool(ints[1]), "com_applied": bool(ints[2]),
                   "amplitude_applied": bool(ints[3]), "station_delay_applied": bool(ints[4]),
                   "spacecraft_delay_applied": bool(ints[5]), "quality_alert": ints[7]},
            range_type=ints[6], line=lineno)
        if cur.time_scale not in (3, 4, 7):
            raise IlrsFormatError(f"{path}:{h2_line}: time scale {cur.time_scale} is not UTC (3, 4 or 7)")
        self.sessions.append(cur)
        self.cur = cur
        self.closed = False
        self.last_range = None
        self.day0 = int(math.floor(float(start.mjd("UTC"))))
        self.start_sod = float(start.seconds_of_day("UTC"))
        self.last_sod = None
        self.day_shift = 0

    def _epoch(self, lineno, tok, ranging=True):
        """The record's epoch from its seconds of day.  The first range of a session takes the day that
        puts it nearest the session's start; each later range moves on a day when its time of day falls
        more than half a day below the last one's (a pass across midnight).  Other records (meteorology,
        calibrations, which may be hours before the pass or belong to the day before) each take the
        day nearest the start, and leave the ranges' count alone."""
        sod = self.num(tok, lineno, "the seconds of day")
        if not -1.0 <= sod < 86401.0:
            raise IlrsFormatError(f"{self.path}:{lineno}: seconds of day {tok} outside 0..86400")
        nearest = int(round((self.start_sod - sod) / 86400.0))
        if not ranging:
            return Epoch.from_day_seconds(self.day0 + nearest, sod, "UTC")
        if self.last_sod is None:
            self.day_shift = nearest
        elif sod < self.last_sod - 43200.0:
            self.day_shift += 1
        self.last_sod = sod
        return Epoch.from_day_seconds(self.day0 + self.day_shift, sod, "UTC")

    def data(self, lineno, rid, f):
        """A range (10, 11), meteorological (20) or calibration (40) record of the current session."""
        path, cur = self.path, self.cur
        ep = self._epoch(lineno, f[0], ranging=rid in ("10", "11"))
        if rid in ("10", "11"):
            tof = self.num(f[1], lineno, "the time of flight")
            if not 0.0 < tof < 10.0:
                raise IlrsFormatError(f"{path}:{lineno}: time of flight {f[1]} s is not a range to a satellite")
            ev = self.num(f[3], lineno, "the epoch event", integer=True)
            if ev not in EPOCH_EVENTS:
                raise IlrsFormatError(f"{path}:{lineno}: epoch event {ev} is not one of {sorted(EPOCH_EVENTS)}")
            if rid == "11":
                r = CrdRange(ep, tof, f[2], ev, "normal point", self.num(f[4], lineno, "the window length"),
                             self.num(f[5], lineno, "the number of ranges", integer=True),
                             self.num(f[6], lineno, "the bin RMS", na_ok=True),
                             self.num(f[10], lineno, "the return rate", na_ok=True), lineno)
            else:
                r = CrdRange(ep, tof, f[2], ev, "full rate", line=lineno)
            if cur.configs and r.config not in cur.configs and len(cur.configs) > 1:
                raise IlrsFormatError(f"{path}:{lineno}: system configuration {r.config!r} has no c0 record")
            if (cur.start - ep) > SESSION_MARGIN_S or (ep - cur.end) > SESSION_MARGIN_S:
                raise IlrsFormatError(f"{path}:{lineno}: range at {ep.iso('UTC', 0)} is outside its session "
                                      f"({cur.start.iso('UTC', 0)} to {cur.end.iso('UTC', 0)}, the h4 record of line "
                                      f"{cur.line})")
            if self.last_range is not None and ep < self.last_range[0]:     # a repeat: see _no_repeated_ranges
                raise IlrsFormatError(f"{path}:{lineno}: range at {ep.iso('UTC', 6)} is before the range of line "
                                      f"{self.last_range[1]} ({self.last_range[0] - ep:.3f} s): the records are out of "
                                      "time order")
            self.last_range = (ep, lineno)
            cur.ranges.append(r)
        elif rid == "20":
            m = CrdMeteo(ep, self.num(f[1], lineno, "the pressure"), self.num(f[2], lineno, "the temperature"),
                         self.num(f[3], lineno, "the humidity"), self.num(f[4], lineno, "the origin", integer=True),
                         lineno)
            if not (500.0 <= m.pressure_mbar <= 1100.0 and 200.0 <= m.temperature_k <= 340.0
                    and 0.0 <= m.humidity_percent <= 100.0):
                raise IlrsFormatError(f"{path}:{lineno}: meteorological values out of range (pressure "
                                      f"{f[1]} mbar, temperature {f[2]} K, humidity {f[3]} %)")
            cur.meteo.append(m)
        elif rid == "40":
            cur.calibrations.append(CrdCalibration(
                ep, self.num(f[1], lineno, "the calibration data type", integer=True), f[2],
                self.num(f[5], lineno, "the target distance", na_ok=True),
                self.num(f[6], lineno, "the system delay"), self.num(f[7], lineno, "the delay shift", na_ok=True),
                self.num(f[8], lineno, "the calibration RMS", na_ok=True), lineno))


def read_crd(path, stations=None) -> list[CrdSession]:
    """The sessions of a CRD file (v1 or v2).  ``stations``: the station ids a fit can use (a SINEX
    file's); a session of any other station is refused with its line."""
    path = Path(path)
    reader = _CrdReader(path, stations)
    for lineno, raw in enumerate(read_lines(path), 1):
        line = raw.strip()
        if line:
            reader.record(lineno, line.split())
    if reader.version is None:
        raise IlrsFormatError(f"{path}: no CRD h1 header")
    _no_repeated_ranges(path, reader.sessions)
    missing = [rid for rid, ok in (("h8", reader.closed), ("h9", reader.ended)) if not ok]
    if missing:
        warnings.warn(f"{path}: ends without its {' and '.join(missing)} record{'s' if len(missing) > 1 else ''} "
                      "(cut short?); the records read are used", InputWarning, stacklevel=2)
    return reader.sessions


def _no_repeated_ranges(path, sessions):
    """A range of a station at the epoch of an earlier one, in its own session or another (a pass
    written twice), is refused naming both lines."""
    seen = {}
    for s in sessions:
        for r in s.ranges:
            key = (s.station_id, int(math.floor(float(r.epoch.mjd("UTC")))), round(float(r.epoch.seconds_of_day("UTC")), 6))
            if key in seen:
                raise IlrsFormatError(f"{path}:{r.line}: range at {r.epoch.iso('UTC', 6)} of station {s.station_id} "
                                      f"repeats the range of line {seen[key]}")
            seen[key] = r.line
