"""The tracking a fit reads: two-way laser ranges from ILRS CRD files and from the toolkit's own CSV,
Parquet and CCSDS TDM measurement files, the stations' SINEX coordinates, and the ranges as
measurements tagged at reception with the passes' meteorological records."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from measurements.container import Measurements
from measurements.ilrs import IlrsFormatError, read_crd, read_sinex
from measurements.slr import Station
from models.constants import C_LIGHT
from models.frames import geodetic_from_itrf
from models.time import Epoch

__all__ = ["Tracking", "read_tracking", "read_stations", "station_objects", "measurements_of", "meteo_of"]


@dataclass
class Tracking:
    sessions: list
    stations: object                 # measurements.ilrs.Stations
    epochs: list                     # transmit epochs of the ranges (Epoch), in session order
    tof: np.ndarray
    station: np.ndarray
    passes: np.ndarray
    files: list
    reference: Epoch | None = None   #: the epoch ``seconds`` count from (the first range's)
    seconds: np.ndarray | None = None  #: the transmit epochs as seconds past ``reference``, for selections

    def __post_init__(self):
        if self.seconds is None and self.epochs:
            self.reference = self.epochs[0]
            self.seconds = np.array([e - self.reference for e in self.epochs])

    def between(self, lo=None, hi=None) -> np.ndarray:
        """The ranges transmitted at or after ``lo`` and before ``hi`` (Epochs; None: no bound)."""
        keep = np.ones(self.seconds.size, bool)
        if lo is not None:
            keep &= self.seconds >= (lo - self.reference)
        if hi is not None:
            keep &= self.seconds < (hi - self.reference)
        return keep

    def epoch_at(self, seconds: float) -> Epoch:
        return self.reference + float(seconds)


#: the CRD h4 range type of two-way ranges, the only kind the fit models
TWO_WAY = 2
RANGE_TYPES = {0: "no ranges (transmit times only)", 1: "one-way ranges", 2: "two-way ranges",
               3: "receive times only", 4: "mixed one- and two-way ranges"}


def _target_key(name: str) -> str:
    return "".join(ch for ch in str(name).lower() if ch.isalnum())


def _check_session(f, s, target):
    """A CRD session the fit can use: two-way ranges (h4 range type 2) of the job's satellite (h3)."""
    if s.range_type != TWO_WAY:
        raise IlrsFormatError(f"{f}:{s.line}: h4 range type {s.range_type} "
                              f"({RANGE_TYPES.get(s.range_type, 'not a CRD range type')}): only two-way ranges (2) "
                              "are fitted")
    if target is not None and _target_key(s.target_name) != _target_key(target):
        raise IlrsFormatError(f"{f}:{s.line}: the session's target (h3) is {s.target_name!r}, ILRS id {s.ilrs_id}, "
                              f"but the job's satellite is {target!r} ('satellite.name')")


def read_tracking(files, stations, target=None) -> Tracking:
    """Two-way laser ranges from ILRS CRD files and from the toolkit's own CSV, Parquet or CCSDS TDM
    measurement files (kind ``slr_range``: half the round trip, tagged at reception; their passes
    carry no meteorological records, so the troposphere falls back to the standard atmosphere).
    ``target``: the job's satellite; a CRD session of another target (h3) is refused, as is one whose
    h4 range type is not two-way."""
    sessions, epochs, tof, sta, passes = [], [], [], [], []
    own = []
    for f in files:
        suffix = Path(f).suffix.lower()
        if suffix in (".csv", ".parquet", ".tdm", ".kvn"):
            own.append(f)
            continue
        for s in read_crd(f, stations=stations.solutions.keys()):
            _check_session(f, s, target)
            k = len(sessions)
            sessions.append(s)
            for r in s.ranges:
                if r.epoch_event != 2:
                    raise IlrsFormatError(f"{f}:{r.line}: epoch event {r.epoch_event}: only ground-transmit time tags "
                                          "(2) of two-way ranges are modelled")
                epochs.append(r.epoch)
                tof.append(r.time_of_flight)
                sta.append(s.station_id)
                passes.append(k)
    next_pass = len(sessions)
    for f in own:
        m = _own_measurements(f)
        keep = m.kind == "slr_range"
        if not keep.any():
            raise IlrsFormatError(f"{f}: no slr_range measurements")
        for code in sorted(set(m.other[keep])):
            if str(code) not in stations.solutions:
                raise IlrsFormatError(f"{f}: station {code} has no coordinates in the SINEX files")
            j = np.nonzero(keep & (m.other == code))[0]
            j = j[np.argsort(m.t[j])]
            gaps = np.concatenate([[True], np.diff(m.t[j]) > 1800.0])   # a pass: no gap above 30 min
            for i, new_pass in zip(j, gaps):
                if new_pass:
                    next_pass += 1
                t_of_flight = 2.0 * float(m.value[i]) / C_LIGHT
                epochs.append(m.epoch + (float(m.t[i]) - t_of_flight))
                tof.append(t_of_flight)
                sta.append(str(code))
                passes.append(next_pass - 1)
    if not epochs:
        raise IlrsFormatError(f"{', '.join(map(str, files))}: no range records")
    return Tracking(sessions, stations, epochs, np.array(tof), np.array(sta, dtype=object), np.array(passes), list(files))


def _own_measurements(path) -> Measurements:
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return Measurements.from_csv(path)
    if suffix == ".parquet":
        return Measurements.from_parquet(path)
    # TDM time tags are absolute (TAI): any reference epoch will do, the ranges carry their own
    return Measurements.from_tdm(path, Epoch("2000-01-01T00:00:00"), sigma=0.01)


def read_stations(job) -> object:
    st = None
    for f in job.sinex:
        st = read_sinex(f, st)
    for f in job.eccentricities:
        st = read_sinex(f, st)
    return st


def station_objects(stations, codes, epoch) -> dict:
    out = {}
    for code in sorted(set(codes)):
        r = stations.position_at(code, epoch)
        lat, lon, h = geodetic_from_itrf(r)
        name = stations.sites.get(code, {}).get("name", code)
        out[code] = Station(code, name, r, float(lat), float(lon), float(h))
    return out


def measurements_of(tr: Tracking, epoch: Epoch, sigma: float, sat: str, select=None) -> Measurements:
    """Two-way ranges (half the round trip) tagged at reception: transmit epoch + time of flight."""
    idx = np.arange(tr.tof.size) if select is None else np.nonzero(select)[0]
    t = tr.seconds[idx] - (epoch - tr.reference) + tr.tof[idx]
    n = idx.size
    return Measurements(epoch, t, ["slr_range"] * n, C_LIGHT * tr.tof[idx] / 2.0, [sigma] * n, [sat] * n,
                        tr.station[idx], tr.passes[idx])


def meteo_of(tr: Tracking, epoch: Epoch) -> dict:
    """Per pass its meteorological records: (seconds past ``epoch``, pressure, temperature, humidity)."""
    if getattr(tr, "_meteo", None) is None:        # the records' times past the tracking's reference, once
        tr._meteo = {k: (np.array([m.epoch - tr.reference for m in s.meteo]), [m.pressure_mbar for m in s.meteo],
                         [m.temperature_k for m in s.meteo], [m.humidity_percent for m in s.meteo])
                     for k, s in enumerate(tr.sessions)}
    shift = epoch - tr.reference
    return {k: (list(t - shift), p, T, h) for k, (t, p, T, h) in tr._meteo.items()}
