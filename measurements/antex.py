"""ANTEX 1.3/1.4 antenna models: GPS satellite phase-centre offsets and nadir-dependent variations by
SVN and validity period, and receiver antennas by type.

Satellite offsets are in the satellite body frame (x, y, z: the file's "NORTH / EAST / UP" columns),
receiver offsets in north, east, up; both in metres here.  Variations are kept on the file's zenith
(nadir) grid, non-azimuth-dependent part, and interpolated linearly.

>>> from models.files import DATA_DIR
>>> atx = read_antex(DATA_DIR / "gps" / "grace-b-2010" / "igs05.atx")
>>> atx.satellite("G11", Epoch("2010-07-27T00:00:00", "GPS")).svn
'G046'
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.time import Epoch

from .container import MeasurementError

__all__ = ["AntexError", "Antenna", "Antex", "read_antex"]


class AntexError(MeasurementError):
    """An ANTEX file that cannot be read, or a satellite without an antenna; names the file and line."""


@dataclass
class Antenna:
    """One antenna: ``kind`` (block or antenna type), ``serial`` (PRN for satellites), ``svn``, the
    validity interval (None: open), and per frequency code ('G01', 'G02') the offset [m] and the
    non-azimuth-dependent variation [m] on the zenith/nadir grid ``zen`` [deg]."""

    kind: str
    serial: str
    svn: str
    line: int
    valid_from: Epoch | None = None
    valid_until: Epoch | None = None
    zen: np.ndarray = field(default_factory=lambda: np.zeros(0))
    offset: dict = field(default_factory=dict)
    pcv: dict = field(default_factory=dict)

    @property
    def is_satellite(self) -> bool:
        return self.svn != "" or (len(self.serial) == 3 and self.serial[0] in "GREC" and self.serial[1:].isdigit())

    def valid(self, when: Epoch) -> bool:
        return (self.valid_from is None or not when < self.valid_from) and \
            (self.valid_until is None or when < self.valid_until)

    def ionosphere_free(self, f1: float, f2: float, codes=("G01", "G02")):
        """(offset [m], variation on :attr:`zen` [m]) of the ionosphere-free combination."""
        a, b = f1 ** 2 / (f1 ** 2 - f2 ** 2), -f2 ** 2 / (f1 ** 2 - f2 ** 2)
        return (a * self.offset[codes[0]] + b * self.offset[codes[1]],
                a * self.pcv[codes[0]] + b * self.pcv[codes[1]])

    def variation(self, angle_deg, values) -> np.ndarray:
        """``values`` (on :attr:`zen`) at zenith/nadir angles ``angle_deg``, linear, held at the ends."""
        return np.interp(angle_deg, self.zen, values)


class Antex:
    """The antennas of one ANTEX file."""

    def __init__(self, path, antennas):
        self.path = Path(path)
        self.antennas = antennas

    def satellite(self, prn: str, when: Epoch) -> Antenna:
        """The antenna of ``prn`` valid at ``when``; refused, naming the file, when there is none."""
        found = [a for a in self.antennas if a.serial == prn and a.is_satellite and a.valid(when)]
        if not found:
            raise AntexError(f"{self.path}: no antenna for satellite {prn} valid on {when.iso('GPS', 0)[:10]}")
        return found[-1]

    def svn_map(self, when: Epoch) -> dict:
        """PRN -> SVN of the satellites with an antenna valid at ``when``."""
        return {a.serial: a.svn for a in self.antennas if a.is_satellite and a.valid(when)}

    def receiver(self, kind: str) -> Antenna:
        """The receiver antenna of type ``kind`` (antenna and radome, as written in the file)."""
        key = " ".join(kind.split())
        for a in self.antennas:
            if not a.is_satellite and " ".join(a.kind.split()) == key:
                return a
        raise AntexError(f"{self.path}: no receiver antenna of type {kind!r}")


def _epoch(line, path, n) -> Epoch:
    try:
        y, mo, d, h, mi = (int(x) for x in line[:30].split())
        sec = float(line[30:43])
    except ValueError:
        raise AntexError(f"{path}:{n}: bad date {line[:43].strip()!r}") from None
    try:
        return Epoch(f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:00", "GPS") + sec
    except ValueError as exc:
        raise AntexError(f"{path}:{n}: impossible date ({exc})") from None


def _floats(text, path, n, what) -> np.ndarray:
    try:
        return np.array([float(x) for x in text.split()])
    except ValueError:
        raise AntexError(f"{path}:{n}: {what} is not a list of numbers: {text.strip()!r}") from None


class _Parse:
    def __init__(self, path):
        self.path, self.ant, self.freq, self.out, self.in_rms = path, None, None, [], False

    def line(self, n, line):
        label = line[60:80].strip()
        body = line[:60]
        path = self.path
        if label == "START OF ANTENNA":
            if self.ant is not None:
                raise AntexError(f"{path}:{n}: 'START OF ANTENNA' inside the antenna of line {self.ant.line}")
            self.ant = Antenna("", "", "", n)
            return
        if self.ant is None:
            if label in ("TYPE / SERIAL NO", "START OF FREQUENCY", "NORTH / EAST / UP"):
                raise AntexError(f"{path}:{n}: '{label}' outside an antenna block")
            return
        a = self.ant
        if label == "TYPE / SERIAL NO":
            a.kind, a.serial, a.svn = line[:20].strip(), line[20:40].strip(), line[40:50].strip()
        elif label == "ZEN1 / ZEN2 / DZEN":
            z1, z2, dz = _floats(body, path, n, "ZEN1 / ZEN2 / DZEN")[:3]
            if not dz > 0 or z2 < z1:
                raise AntexError(f"{path}:{n}: zenith grid {z1} to {z2} by {dz} is not increasing")
            a.zen = np.arange(z1, z2 + 0.5 * dz, dz)
        elif label == "VALID FROM":
            a.valid_from = _epoch(line, path, n)
        elif label == "VALID UNTIL":
            a.valid_until = _epoch(line, path, n)
        elif label in ("START OF FREQ RMS", "END OF FREQ RMS"):
            self.in_rms = label == "START OF FREQ RMS"
        elif self.in_rms:
            return
        elif label == "START OF FREQUENCY":
            self.freq = line[3:6]
        elif label == "NORTH / EAST / UP":
            v = _floats(body, path, n, "NORTH / EAST / UP")
            if v.size != 3 or self.freq is None:
                raise AntexError(f"{path}:{n}: 'NORTH / EAST / UP' needs three values inside a frequency block")
            a.offset[self.freq] = v * 1e-3
        elif label == "END OF FREQUENCY":
            self.freq = None
        elif label == "END OF ANTENNA":
            missing = [f for f in a.offset if f not in a.pcv]
            if missing:
                raise AntexError(f"{path}:{n}: the antenna of line {a.line} has no NOAZI values for {missing}")
            self.out.append(a)
            self.ant = None
        elif self.freq is not None and line[3:8] == "NOAZI":
            v = _floats(line[8:], path, n, "NOAZI")
            if v.size != a.zen.size:
                raise AntexError(f"{path}:{n}: NOAZI has {v.size} values, the zenith grid {a.zen.size}")
            a.pcv[self.freq] = v * 1e-3


def read_antex(path) -> Antex:
    """Read an ANTEX file; malformed blocks are refused with the file and line."""
    path = Path(path)
    if not path.exists():
        raise AntexError(f"{path}: file not found")
    text = path.read_bytes().decode("ascii", errors="replace").replace("\r\n", "\n")
    lines = text.split("\n")
    if not lines or "ANTEX VERSION / SYST" not in lines[0]:
        raise AntexError(f"{path}:1: not an ANTEX file (no 'ANTEX VERSION / SYST' line)")
    p = _Parse(path)
    for n, line in enumerate(lines, 1):
        p.line(n, line)
    if p.ant is not None:
        raise AntexError(f"{path}:{len(lines)}: the file ends inside the antenna of line {p.ant.line}")
    if not p.out:
        raise AntexError(f"{path}: no antennas")
    return Antex(path, p.out)
