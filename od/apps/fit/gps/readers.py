"""The GPS fit's inputs: the receiver's observations, the GPS orbits and clocks (checked to cover the
observations), the antenna model, and the reference orbit."""
from __future__ import annotations

from dataclasses import dataclass
from datetime import date

import numpy as np

from measurements.antex import read_antex
from measurements.container import MeasurementError
from measurements.gps import read_sp3
from measurements.rinex import read_rinex_obs
from models.time import Epoch

__all__ = ["GpsInputs", "read_inputs", "read_reference_orbit", "ReferenceOrbit"]


@dataclass
class ReferenceOrbit:
    """An Earth-fixed orbit: ``t`` seconds past ``epoch`` (GPS time), ``r``, ``v`` (N,3) [m, m/s]."""
    path: object
    epoch: Epoch
    t: np.ndarray
    r: np.ndarray
    v: np.ndarray

    def at(self, t) -> tuple:
        """(r, v) at times t (s past :attr:`epoch`), by cubic Hermite interpolation between records."""
        t = np.asarray(t, float)
        if t.size and (t.min() < self.t[0] - 1e-6 or t.max() > self.t[-1] + 1e-6):
            raise ValueError(f"{self.path}: times outside the reference orbit [{self.t[0]:.0f}, {self.t[-1]:.0f}] s")
        k = np.clip(np.searchsorted(self.t, t) - 1, 0, self.t.size - 2)
        h = (self.t[k + 1] - self.t[k])[:, None]
        s = ((t - self.t[k])[:, None]) / h
        p0, p1, m0, m1 = self.r[k], self.r[k + 1], self.v[k] * h, self.v[k + 1] * h
        h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        r = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
        dv = (6 * s ** 2 - 6 * s) * p0 + (3 * s ** 2 - 4 * s + 1) * m0 + (-6 * s ** 2 + 6 * s) * p1 + (3 * s ** 2 - 2 * s) * m1
        return r, dv / h


def read_reference_orbit(path, epoch: Epoch) -> ReferenceOrbit:
    """An orbit as ``day/month/year, hh:mm:ss, x, y, z [km], vx, vy, vz [dm/s]`` lines (GPS time,
    Earth-fixed), as CODE's GRACE orbits are distributed by LEOGPS; refused with file and line."""
    days, secs, r, v = [], [], [], []
    text = open(path, encoding="ascii", errors="replace").read().replace("\r\n", "\n")
    for n, line in enumerate(text.split("\n"), 1):
        if not line.strip():
            continue
        f = line.split(",")
        if len(f) != 8:
            raise MeasurementError(f"{path}:{n}: expected 8 comma-separated fields (date, time, x, y, z, vx, vy, vz), "
                                   f"found {len(f)}")
        try:
            d, mo, y = (int(x) for x in f[0].split("/"))
            hh, mi, ss = f[1].split(":")
            days.append(date(y, mo, d).toordinal())
            secs.append(int(hh) * 3600.0 + int(mi) * 60.0 + float(ss))
            vals = [float(x) for x in f[2:]]
        except ValueError as exc:
            raise MeasurementError(f"{path}:{n}: not a reference-orbit line ({exc}): {line.strip()[:60]!r}") from None
        if not np.all(np.isfinite(vals)) or not 0.0 <= secs[-1] < 86401.0:
            raise MeasurementError(f"{path}:{n}: a time or value out of range: {line.strip()[:60]!r}")
        r.append(vals[:3])
        v.append(vals[3:])
    if not days:
        raise MeasurementError(f"{path}: no orbit records")
    first = date.fromordinal(days[0])
    e0 = Epoch(f"{first.isoformat()}T00:00:00", "GPS")          # GPS time: no leap seconds within the file
    t = (np.array(days) - days[0]) * 86400.0 + np.array(secs) + (e0 - epoch)
    if len(t) < 2:
        raise MeasurementError(f"{path}: fewer than two orbit records")
    if np.any(np.diff(t) <= 0):
        n = int(np.nonzero(np.diff(t) <= 0)[0][0]) + 2
        raise MeasurementError(f"{path}:{n}: the time does not follow the record before")
    return ReferenceOrbit(path, epoch, t, np.array(r) * 1e3, np.array(v) * 0.1)


@dataclass
class GpsInputs:
    obs: object
    orbits: object
    antex: object
    reference: ReferenceOrbit | None
    rotation: object


def read_inputs(job, rotation_for) -> GpsInputs:
    """Read the job's files; ``rotation_for(epoch)`` gives the Earth rotation of the fit's epoch (the
    first observation).  The orbits must cover the observations fitted, with the interpolation's
    half-window (5 records) on each side."""
    obs = read_rinex_obs(job.observations)
    rot = rotation_for(obs.epoch)
    try:
        orbits = read_sp3(job.orbits, rot)
    except ValueError as exc:
        raise MeasurementError(str(exc)) from None
    t_end = min(float(obs.t[-1]), job.hours * 3600.0)
    step = float(np.median(np.diff(orbits.ts)))
    need0, need1 = -4.5 * step, t_end + 4.5 * step
    if orbits.ts[0] > need0 or orbits.ts[-1] < need1:
        first, last = (rot.epoch + float(orbits.ts[0])).iso("GPS", 0), (rot.epoch + float(orbits.ts[-1])).iso("GPS", 0)
        raise MeasurementError(f"{job.orbits[0]}: the GPS orbits ({first} to {last}) do not cover the observations "
                               f"of {job.observations} with the interpolation window (from "
                               f"{(rot.epoch + need0).iso('GPS', 0)} to {(rot.epoch + need1).iso('GPS', 0)}): give the "
                               "files of the days before and after")
    missing = sorted(set(s for s in obs.sats if s.startswith("G")) - set(orbits.prns))
    if missing:
        raise MeasurementError(f"{job.orbits[0]}: no orbit for {', '.join(missing)} observed in {job.observations}")
    antex = read_antex(job.antex) if job.antex is not None else None
    if antex is not None and job.corrections["satellite_antenna"]:
        for s in obs.sats:
            antex.satellite(s, obs.epoch)           # refused, naming the file, when a satellite has none
    ref = read_reference_orbit(job.reference, obs.epoch) if job.reference is not None else None
    return GpsInputs(obs, orbits, antex, ref, rot)
