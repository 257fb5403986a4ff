"""Epochs in UTC, TAI, TT and GPS time.

An :class:`Epoch` stores TAI as an integer Modified Julian Day plus seconds of
that day, so that differences over years keep picosecond resolution.  It may
hold one epoch or an array of them.  Leap seconds come from ERFA's table
(``erfa.dat``), which pyerfa keeps current.

>>> t0 = Epoch("2004-09-29T00:00:00", scale="UTC")
>>> t1 = t0 + 3600.0
>>> float(t1 - t0)
3600.0
>>> t0.iso("TAI")
'2004-09-29T00:00:32.000000'
"""
from __future__ import annotations

import re
from datetime import datetime

import erfa
import numpy as np

TT_TAI = 32.184       #: TT - TAI [s]
TAI_GPS = 19.0        #: TAI - GPS [s]
_DAY = 86400.0
_SCALES = ("UTC", "TAI", "TT", "GPS")
_ISO = re.compile(r"^\s*(\d{4})-(\d{2})-(\d{2})(?:[T ](\d{2}):(\d{2})(?::(\d{2}(?:\.\d*)?))?)?\s*Z?\s*$")


def _check_scale(scale: str) -> str:
    s = scale.upper()
    if s not in _SCALES:
        raise ValueError(f"unknown time scale {scale!r}; use one of {_SCALES}")
    return s


def _utc_to_tai_offset(day: np.ndarray, sec: np.ndarray) -> np.ndarray:
    """TAI-UTC [s] for UTC dates given as MJD day + seconds of day."""
    day = np.atleast_1d(day)
    sec = np.atleast_1d(sec)
    iy, im, idd, _ = erfa.jd2cal(2400000.5 + day.astype(float), np.zeros(day.shape))
    return erfa.dat(iy, im, idd, np.clip(sec / _DAY, 0.0, 1.0))


class Epoch:
    """One epoch or an array of epochs.

    ``Epoch("2004-09-29T12:00:00", scale="UTC")``, ``Epoch.from_mjd(53277.5, "TT")``,
    ``Epoch.from_datetime(dt)``.  ``t + seconds`` and ``t2 - t1`` (seconds) work
    element-wise; ``t.mjd("TT")``, ``t.jd("TT")`` (two-part), ``t.iso("UTC")``.
    """

    __slots__ = ("_day", "_sec")

    def __init__(self, value=None, scale: str = "UTC", *, _day=None, _sec=None):
        if value is None:
            day, sec = np.asarray(_day, dtype=np.int64), np.asarray(_sec, dtype=float)
            self._day, self._sec = self._normalise(day, sec)
            return
        if isinstance(value, Epoch):
            self._day, self._sec = value._day, value._sec
            return
        if isinstance(value, (str, np.str_)) or (isinstance(value, (list, tuple, np.ndarray))
                                                 and len(value) and isinstance(np.asarray(value).flat[0], str)):
            strings = np.atleast_1d(np.asarray(value, dtype=str))
            parts = [self._parse_iso(s) for s in strings.ravel()]
            day = np.array([p[0] for p in parts], dtype=np.int64).reshape(strings.shape)
            sec = np.array([p[1] for p in parts], dtype=float).reshape(strings.shape)
            if np.ndim(value) == 0:
                day, sec = day[0], sec[0]
            self._day, self._sec = self._to_tai(day, sec, _check_scale(scale))
            return
        raise TypeError("Epoch(value) takes an ISO string (or array of them) or an Epoch; "
                        "use Epoch.from_mjd / from_datetime / from_jd for numbers")

    # ---------------------------------------------------------------- construction
    @staticmethod
    def _parse_iso(s: str):
        s = str(s)
        m = _ISO.match(s)
        if not m:
            raise ValueError(f"cannot parse epoch {s!r}: expected ISO 8601 'YYYY-MM-DDTHH:MM:SS[.fff]'")
        y, mo, d = int(m[1]), int(m[2]), int(m[3])
        h, mi = int(m[4] or 0), int(m[5] or 0)
        s_ = float(m[6] or 0.0)
        if not (1 <= mo <= 12 and 1 <= d <= 31 and h < 24 and mi < 60 and s_ < 61):
            raise ValueError(f"epoch {s!r} has a field out of range")
        leap = y % 4 == 0 and (y % 100 != 0 or y % 400 == 0)
        days_in_month = (31, 29 if leap else 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31)[mo - 1]
        if d > days_in_month:
            raise ValueError(f"epoch {s!r}: {y}-{mo:02d} has {days_in_month} days, not {d}")
        if s_ >= 60 and not (h == 23 and mi == 59):
            raise ValueError(f"epoch {s!r}: seconds of 60 or more only in the last minute of a day (a leap second)")
        _, mjd = erfa.cal2jd(y, mo, d)
        return int(round(float(mjd))), h * 3600.0 + mi * 60.0 + s_

    @classmethod
    def _to_tai(cls, day, sec, scale):
        day = np.asarray(day, dtype=np.int64)
        sec = np.asarray(sec, dtype=float)
        if scale == "UTC":
            off = _utc_to_tai_offset(day, sec).reshape(np.shape(sec))
            sec = sec + off
        elif scale == "TT":
            sec = sec - TT_TAI
        elif scale == "GPS":
            sec = sec + TAI_GPS
        return cls._normalise(day, sec)

    @staticmethod
    def _normalise(day, sec):
        shift = np.floor(sec / _DAY).astype(np.int64)
        return day + shift, sec - shift * _DAY

    @classmethod
    def from_mjd(cls, mjd, scale: str = "UTC") -> "Epoch":
        mjd = np.asarray(mjd, dtype=float)
        day = np.floor(mjd).astype(np.int64)
        return cls(None, _day=0, _sec=0)._replace(*cls._to_tai(day, (mjd - day) * _DAY, _check_scale(scale)))

    @classmethod
    def from_jd(cls, jd1, jd2=0.0, scale: str = "UTC") -> "Epoch":
        jd1 = np.asarray(jd1, dtype=float) - 2400000.5
        jd2 = np.asarray(jd2, dtype=float)
        d1 = np.floor(jd1)
        day = d1.astype(np.int64)
        sec = ((jd1 - d1) + jd2) * _DAY
        return cls(None, _day=0, _sec=0)._replace(*cls._to_tai(day, sec, _check_scale(scale)))

    @classmethod
    def from_datetime(cls, dt: datetime, scale: str = "UTC") -> "Epoch":
        return cls(dt.strftime("%Y-%m-%dT%H:%M:%S.%f"), scale=scale)

    @classmethod
    def from_day_seconds(cls, mjd_day, seconds, scale: str = "UTC") -> "Epoch":
        """From an integer MJD and seconds of that day in ``scale`` (lossless)."""
        return cls(None, _day=0, _sec=0)._replace(*cls._to_tai(mjd_day, seconds, _check_scale(scale)))

    def _replace(self, day, sec):
        self._day, self._sec = np.asarray(day, dtype=np.int64), np.asarray(sec, dtype=float)
        return self

    # ---------------------------------------------------------------- scales
    def _in_scale(self, scale: str):
        """(day, sec) of this epoch expressed in ``scale``."""
        scale = _check_scale(scale)
        if scale == "TAI":
            return self._day, self._sec
        if scale == "TT":
            return self._normalise(self._day, self._sec + TT_TAI)
        if scale == "GPS":
            return self._normalise(self._day, self._sec - TAI_GPS)
        # UTC: iterate TAI-UTC (the offset is piecewise constant; two passes suffice)
        day, sec = self._day, self._sec
        off = _utc_to_tai_offset(*self._normalise(day, sec - 37.0)).reshape(np.shape(sec))
        for _ in range(2):
            d2, s2 = self._normalise(day, sec - off)
            off = _utc_to_tai_offset(d2, s2).reshape(np.shape(sec))
        return self._normalise(day, sec - off)

    def mjd(self, scale: str = "UTC"):
        d, s = self._in_scale(scale)
        return d + s / _DAY

    def jd(self, scale: str = "TT"):
        """Two-part Julian date (jd1, jd2) in ``scale``, as ERFA functions take it."""
        d, s = self._in_scale(scale)
        return d + 2400000.5, s / _DAY

    def seconds_of_day(self, scale: str = "UTC"):
        return self._in_scale(scale)[1]

    def iso(self, scale: str = "UTC", digits: int = 6):
        d, s = self._in_scale(scale)
        dd = np.atleast_1d(d)
        ss = np.atleast_1d(s)
        out = []
        for di, si in zip(dd.ravel(), ss.ravel()):
            y, m, day, _ = erfa.jd2cal(2400000.5 + float(di), 0.0)
            h = int(si // 3600)
            mi = int((si - 3600 * h) // 60)
            sec = si - 3600 * h - 60 * mi
            sec_txt = f"{sec:0{3 + digits if digits else 2}.{digits}f}"
            if sec_txt.startswith("60"):           # rounding carried into the next minute
                return (self + (10.0 ** -digits)).iso(scale, digits) if np.ndim(d) == 0 else None
            out.append(f"{int(y):04d}-{int(m):02d}-{int(day):02d}T{h:02d}:{mi:02d}:{sec_txt}")
        return out[0] if np.ndim(d) == 0 else np.array(out).reshape(np.shape(d))

    # ---------------------------------------------------------------- arithmetic
    def __add__(self, seconds):
        return Epoch(None, _day=self._day, _sec=self._sec + np.asarray(seconds, dtype=float))

    def __sub__(self, other):
        if isinstance(other, Epoch):
            return (self._day - other._day) * _DAY + (self._sec - other._sec)
        return self + (-np.asarray(other, dtype=float))

    def __eq__(self, other):
        return isinstance(other, Epoch) and np.all(self - other == 0.0)

    def __lt__(self, other):
        return self - other < 0

    def __getitem__(self, idx):
        return Epoch(None, _day=self._day[idx], _sec=self._sec[idx])

    def __len__(self):
        return len(self._sec)

    @property
    def shape(self):
        return np.shape(self._sec)

    def __repr__(self):
        if np.ndim(self._sec) == 0:
            return f"Epoch('{self.iso('UTC')}', scale='UTC')"
        return f"Epoch(array of {self._sec.size}, first {self[0].iso('UTC') if self._sec.size else '-'} UTC)"
