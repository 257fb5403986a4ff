"""RINEX observation files, versions 2.x and 3.x, plain or Hatanaka-compressed (Compact RINEX).

:func:`read_rinex_obs` returns a :class:`RinexObservations`: the epochs (GPS time), the satellites,
and for every observation type an (epochs, satellites) array with NaN where nothing was observed,
with the loss-of-lock and signal-strength indicators beside it.  Event flags are kept:

- 0 and 1 (power failure before the epoch) are observation epochs; 1 is recorded as an event;
- 2-5 (antenna moving, new occupation, header lines, external event) are followed by that many
  special records, which are kept as text in :attr:`RinexObservations.events`;
- 6 (cycle-slip records) lists satellites with observations; they are recorded as events and the
  slipped satellites' loss-of-lock indicators at the next observation epoch are set.

Compact RINEX (``.crx``, ``.??d``) goes through the ``hatanaka`` package.  Windows line endings are
accepted.  Every refusal names the file and line: a file cut short inside an epoch, an epoch whose
satellite count does not match its records, an unknown observation type, a malformed epoch line or
value, a corrupt compact file.

>>> from models.files import DATA_DIR
>>> obs = read_rinex_obs(DATA_DIR / "gps" / "grace-b-2010" / "GRCB2080.10D")
>>> obs.types[:5], obs.t.size, len(obs.sats)
(['L1', 'L2', 'C1', 'P1', 'P2'], 8640, 30)
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path

import numpy as np

from models.time import Epoch

from .container import MeasurementError

__all__ = ["RinexError", "RinexObservations", "read_rinex_obs", "decompress", "OBS_TYPE_2", "OBS_TYPE_3"]

#: RINEX 2.x observation codes: code, phase, Doppler, signal strength on bands 1, 2, 5-8, and the
#: spaceborne-receiver extension of 2.20 (LA..LD, SA..SD, CA..CD: C/A- and P-tracking variants)
OBS_TYPE_2 = re.compile(r"^(?:[CPLDS][125678]|[CLSD][ABCD]|T[12])$")
#: RINEX 3.x: type, band, attribute (RINEX 3.05 table 4)
OBS_TYPE_3 = re.compile(r"^[CLDSX][1-9][A-Z]$")
_SYSTEMS = "GRESCJI"


class RinexError(MeasurementError):
    """A RINEX file that cannot be read; the message names the file and line."""


@dataclass
class RinexObservations:
    """The observations of one RINEX file.  ``t``: seconds of GPS time past :attr:`epoch` (the first
    observation epoch); ``obs[type]``, ``lli[type]``, ``ssi[type]``: (epochs, satellites) arrays."""

    path: Path
    version: float
    epoch: Epoch
    t: np.ndarray
    sats: list
    types: list
    obs: dict
    lli: dict
    ssi: dict
    flags: np.ndarray                      #: the event flag of each observation epoch (0 or 1)
    clock: np.ndarray                      #: receiver clock offsets of the epoch lines [s] (NaN: not given)
    header: dict = field(default_factory=dict)
    events: list = field(default_factory=list)     #: (line, epoch or None, flag, [records])
    interval: float | None = None

    def index(self, sat: str) -> int:
        return self.sats.index(sat)

    def observed(self, kind: str) -> np.ndarray:
        """(epochs, satellites) mask of a finite ``kind`` observation."""
        return np.isfinite(self.obs[kind]) if kind in self.obs else np.zeros((self.t.size, len(self.sats)), bool)


def decompress(path: Path) -> str:
    """The text of ``path``: Compact RINEX is expanded with ``hatanaka``; gzip/Z through it too."""
    raw = Path(path).read_bytes()
    compact = raw[:80].find(b"COMPACT RINEX FORMAT") >= 0
    packed = raw[:2] in (b"\x1f\x8b", b"\x1f\x9d")
    if compact or packed:
        try:
            import hatanaka
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                raw = hatanaka.decompress(raw)
            if caught:                       # crx2rnx skips what it cannot decode: nothing may be lost silently
                raise ValueError(str(caught[0].message))
        except Exception as exc:                               # noqa: BLE001 - the library's own message is shown
            raise RinexError(f"{path}: not a readable compact RINEX file: {str(exc).strip() or type(exc).__name__}") \
                from None
        if isinstance(raw, str):
            raw = raw.encode()
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise RinexError(f"{path}:{line}: not an ASCII RINEX file (byte {raw[exc.start]:#04x})") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


# ----------------------------------------------------------------------------- header

def _header(lines, path):
    """(header dict label -> [content], version, system, types {sys: [..]}, first line after the header)."""
    hdr: dict = {}
    for n, line in enumerate(lines):
        label = line[60:80].strip()
        hdr.setdefault(label, []).append(line[:60])
        if label == "END OF HEADER":
            break
    else:
        raise RinexError(f"{path}: no 'END OF HEADER' line: not a RINEX observation file")
    if "RINEX VERSION / TYPE" not in hdr:
        raise RinexError(f"{path}:1: no 'RINEX VERSION / TYPE' line: not a RINEX file")
    vt = hdr["RINEX VERSION / TYPE"][0]
    try:
        version = float(vt[:9])
    except ValueError:
        raise RinexError(f"{path}:1: bad RINEX version {vt[:9]!r}") from None
    if vt[20:21] not in ("O", "o"):
        raise RinexError(f"{path}:1: file type {vt[20:21]!r} is not 'O' (observation data)")
    if not 2.0 <= version < 4.0:
        raise RinexError(f"{path}:1: RINEX version {version} is not 2.x or 3.x")
    system = (vt[40:41] or "G").strip() or "G"
    types = _types(lines, hdr, version, system, path)
    return hdr, version, system, types, n + 1


def _types(lines, hdr, version, system, path):
    label = "# / TYPES OF OBSERV" if version < 3 else "SYS / # / OBS TYPES"
    where = {i + 1 for i, l in enumerate(lines[:2000]) if l[60:80].strip() == label}
    if label not in hdr:
        raise RinexError(f"{path}: no '{label}' header line")
    types: dict = {}
    if version < 3:
        recs = hdr[label]
        n = int(recs[0][:6])
        codes = [c for rec in recs for c in rec[6:60].split()]
        if len(codes) != n:
            raise RinexError(f"{path}:{min(where)}: '{label}' announces {n} types but lists {len(codes)}")
        for c in codes:
            if not OBS_TYPE_2.match(c):
                raise RinexError(f"{path}:{min(where)}: unknown observation type {c!r}")
        for s in (_SYSTEMS if system == "M" else system):
            types[s] = codes
        return types
    cur = None
    for rec in hdr[label]:
        if rec[0] != " ":
            cur, n = rec[0], int(rec[3:6])
            types[cur] = []
            types[cur + "#"] = n
        if cur is None:
            raise RinexError(f"{path}:{min(where)}: '{label}' continuation before a system line")
        types[cur].extend(rec[7:60].split())
    for s in [k for k in types if not k.endswith("#")]:
        if len(types[s]) != types.pop(s + "#"):
            raise RinexError(f"{path}:{min(where)}: '{label}' for system {s} announces a different number of types "
                             f"than it lists")
        for c in types[s]:
            if not OBS_TYPE_3.match(c):
                raise RinexError(f"{path}:{min(where)}: unknown observation type {c!r} (system {s})")
    return types


# ----------------------------------------------------------------------------- records

_DIGIT = np.zeros(256, np.int64) - 1
_DIGIT[ord("0"):ord("9") + 1] = np.arange(10)
_SCALE = np.array([10 ** (12 - i) if i < 10 else (10 ** (13 - i) if i > 10 else 0) for i in range(14)], np.int64)


def _parse_fields(text: np.ndarray, lines: np.ndarray, path):
    """Values (NaN where blank), LLI and SSI of F14.3 I1 I1 fields, all at once.

    ``text``: (n, k, 16) uint8; ``lines``: (n, k) file line of each field (for the refusal)."""
    v = text[..., :14]
    blank = np.all(v == 32, axis=-1)
    dig = _DIGIT[v]
    minus = v == ord("-")
    ok = (dig >= 0) | (v == 32) | minus
    ok[..., 10] = (v[..., 10] == ord(".")) | blank
    bad = ~np.all(ok, axis=-1) & ~blank
    if bad.any():
        i = np.argwhere(bad)[0]
        raise RinexError(f"{path}:{lines[tuple(i)]}: observation {bytes(v[tuple(i)]).decode().strip()!r} is not "
                         "an F14.3 number")
    milli = np.sum(np.where(dig >= 0, dig, 0) * _SCALE, axis=-1)
    val = np.where(np.any(minus, axis=-1), -milli, milli) / 1000.0
    val[blank] = np.nan
    ind = []
    for c in (14, 15):
        d = _DIGIT[text[..., c]]
        badi = (d < 0) & (text[..., c] != 32)
        if badi.any():
            i = np.argwhere(badi)[0]
            raise RinexError(f"{path}:{lines[tuple(i)]}: bad loss-of-lock or signal-strength indicator "
                             f"{chr(text[tuple(i)][c])!r}")
        ind.append(np.where(d < 0, 0, d).astype(np.int8))
    return val, ind[0], ind[1]


_EPOCH2 = re.compile(r"^ (\d\d| \d) (\s?\d{1,2}) (\s?\d{1,2}) (\s?\d{1,2}) (\s?\d{1,2}) ([ \d]\d\.\d{7})  ([0-6])([ \d]{3})")
_EPOCH3 = re.compile(r"^> (\d{4}) (\s?\d{1,2}) (\s?\d{1,2}) (\s?\d{1,2}) (\s?\d{1,2}) ([ \d]\d\.\d{7})  ([0-6])([ \d]{3})")


def _epoch_of(m, version, where):
    """(day number, seconds of day, ISO minute) of an epoch line (GPS time: no leap seconds)."""
    y = int(m[1])
    if version < 3:
        y += 2000 if y < 80 else 1900
    mo, d, h, mi = (int(m[k]) for k in range(2, 6))
    sec = float(m[6])
    try:
        day = date(y, mo, d).toordinal()
    except ValueError as exc:
        raise RinexError(f"{where}: impossible epoch ({exc})") from None
    if h > 23 or mi > 59 or sec >= 61.0:
        raise RinexError(f"{where}: impossible epoch time {h:02d}:{mi:02d}:{sec:010.7f}")
    return day, h * 3600.0 + mi * 60.0 + sec, f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:00"


class _Reader:
    """Walks the records after the header, collecting observations per (epoch, satellite)."""

    def __init__(self, lines, start, version, types, path):
        self.lines, self.k, self.version, self.types, self.path = lines, start, version, types, path
        self.epochs, self.flags, self.clock = [], [], []
        self.rows: dict = {}                  # system -> [(epoch index, sat, fields text, first line)]
        self.slip_marks: list = []            # (epoch index, sat) after a cycle-slip record (flag 6)
        self.events: list = []
        self.slipped: set = set()

    def where(self, k=None):
        return f"{self.path}:{(self.k if k is None else k) + 1}"

    def run(self):
        pat = _EPOCH2 if self.version < 3 else _EPOCH3
        while self.k < len(self.lines):
            line = self.lines[self.k]
            if not line.strip():
                self.k += 1
                continue
            m = pat.match(line)
            if not m:
                raise RinexError(f"{self.where()}: expected an epoch line, found {line.rstrip()[:60]!r}")
            flag, count = int(m[7]), int(m[8])
            if flag in (2, 3, 4, 5):
                self._special(m, flag, count)
            else:
                self._epoch(m, flag, count, line)

    def _special(self, m, flag, count):
        start = self.k
        e = _epoch_of(m, self.version, self.where())[2] if m[1].strip() and int(m[2]) else None
        if self.k + count >= len(self.lines):
            raise RinexError(f"{self.where()}: event flag {flag} announces {count} records, the file ends first")
        recs = self.lines[self.k + 1:self.k + 1 + count]
        self.events.append((start + 1, e, flag, [r.rstrip() for r in recs]))
        self.k += 1 + count

    def _sat_list(self, line, count):
        """RINEX 2: satellites 12 per line from column 33, continuation lines for more."""
        sats, k = [], self.k
        text = line[32:68]
        while True:
            for j in range(0, 36, 3):
                s = text[j:j + 3]
                if len(sats) < count and s.strip():
                    sats.append(s[0].replace(" ", "G") + s[1:].replace(" ", "0"))
            if len(sats) >= count:
                break
            k += 1
            if k >= len(self.lines):
                raise RinexError(f"{self.where()}: the epoch lists {count} satellites; the file ends inside the list")
            nxt = self.lines[k]
            if nxt[:32].strip():
                raise RinexError(f"{self.where(k)}: the epoch at line {self.k + 1} announces {count} satellites "
                                 f"but lists {len(sats)}")
            text = nxt[32:68]
        self.k = k
        return sats

    def _epoch(self, m, flag, count, line):
        start = self.k
        e = _epoch_of(m, self.version, self.where())
        clk = line[68:80].strip() if self.version < 3 else line[41:56].strip()
        sats = self._sat_list(line, count) if self.version < 3 else None
        self.k += 1
        records = []
        for j in range(count):
            records.append((sats[j], *self._record2(start, count, j)) if self.version < 3
                           else self._record3(start, count, j))
        if flag == 6:
            self.events.append((start + 1, e[2], 6, [r[0] for r in records]))
            self.slipped.update(r[0] for r in records)
            return
        if flag == 1:
            self.events.append((start + 1, e[2], 1, []))
        if self.epochs and not (e[0] - self.epochs[-1][0]) * 86400.0 + e[1] - self.epochs[-1][1] > 0:
            raise RinexError(f"{self.path}:{start + 1}: epoch {e[2][:16]} {e[1] % 60:.7f} s does not follow the one "
                             "before")
        idx = len(self.epochs)
        self.epochs.append(e)
        self.flags.append(flag)
        try:
            self.clock.append(float(clk) if clk else np.nan)
        except ValueError:
            raise RinexError(f"{self.path}:{start + 1}: receiver clock offset {clk!r} is not a number") from None
        for s, body, ln in records:
            if s in self.slipped:
                self.slip_marks.append((idx, s))
                self.slipped.discard(s)
            self.rows.setdefault(s[0], []).append((idx, s, body, ln))

    def _obs_line(self, start, count, j):
        if self.k >= len(self.lines):
            raise RinexError(f"{self.path}:{self.k}: the file ends inside the epoch at line {start + 1} "
                             f"({j} of its {count} satellites read)")
        line = self.lines[self.k]
        if (_EPOCH2 if self.version < 3 else _EPOCH3).match(line) and (self.version >= 3 or line[28:29] in "0123456"):
            raise RinexError(f"{self.where()}: the epoch at line {start + 1} announces {count} satellites but has "
                             f"records for {j}")
        self.k += 1
        return line

    def _record2(self, start, count, j):
        """(the record's fields as one string, its first line); RINEX 2 writes five fields a line."""
        n = len(self.types.get("G") or next(iter(self.types.values())))
        first = self.k + 1
        body = "".join(self._obs_line(start, count, j)[:80].ljust(80) for _ in range(0, n, 5))
        return body[:16 * n], first

    def _record3(self, start, count, j):
        line = self._obs_line(start, count, j)
        s = line[:3].replace(" ", "0")
        if not re.match(rf"^[{_SYSTEMS}]\d\d$", s):
            raise RinexError(f"{self.path}:{self.k}: expected a satellite record of the epoch at line {start + 1}, "
                             f"found {line.rstrip()[:40]!r}")
        types = self.types.get(s[0])
        if types is None:
            raise RinexError(f"{self.path}:{self.k}: satellite {s} of a system the header declares no types for")
        return s, line[3:3 + 16 * len(types)].ljust(16 * len(types)), self.k


def _arrays(rd, types, n_epochs):
    """The (epochs, satellites) arrays of every type from the collected records."""
    sats = sorted({r[1] for rows in rd.rows.values() for r in rows})
    col = {s: i for i, s in enumerate(sats)}
    all_types = list(dict.fromkeys(c for v in types.values() for c in v))
    obs = {c: np.full((n_epochs, len(sats)), np.nan) for c in all_types}
    lli = {c: np.zeros((n_epochs, len(sats)), np.int8) for c in all_types}
    ssi = {c: np.zeros((n_epochs, len(sats)), np.int8) for c in all_types}
    for system, rows in rd.rows.items():
        codes = types.get(system) or types.get("G")
        k = len(codes)
        text = np.frombuffer("".join(r[2] for r in rows).encode("ascii"), np.uint8).reshape(len(rows), k, 16)
        first = np.array([r[3] for r in rows])
        lines = first[:, None] + (np.arange(k)[None, :] // 5 if rd.version < 3 else np.zeros((1, k), np.int64))
        val, li, si = _parse_fields(text, lines, rd.path)
        ei = np.array([r[0] for r in rows])
        ci = np.array([col[r[1]] for r in rows])
        for j, c in enumerate(codes):
            obs[c][ei, ci], lli[c][ei, ci], ssi[c][ei, ci] = val[:, j], li[:, j], si[:, j]
    for idx, s in rd.slip_marks:
        for c in all_types:
            if c.startswith("L"):
                lli[c][idx, col[s]] |= 1
    return sats, all_types, obs, lli, ssi


def read_rinex_obs(path) -> RinexObservations:
    """Read a RINEX 2.x or 3.x observation file (plain or compact); see the module docstring."""
    path = Path(path)
    if not path.exists():
        raise RinexError(f"{path}: file not found")
    lines = decompress(path).split("\n")
    if lines and lines[-1] == "":                # the file's final newline
        lines.pop()
    hdr, version, system, types, start = _header(lines, path)
    rd = _Reader(lines, start, version, types, path)
    rd.run()
    if not rd.epochs:
        raise RinexError(f"{path}: no observation epochs")
    sats, all_types, obs, lli, ssi = _arrays(rd, types, len(rd.epochs))
    day0, sec0, iso0 = rd.epochs[0]
    e0 = Epoch(iso0, "GPS") + sec0 % 60.0
    t = np.array([(d - day0) * 86400.0 + (s - sec0) for d, s, _ in rd.epochs])
    interval = float(hdr["INTERVAL"][0][:10]) if "INTERVAL" in hdr and hdr["INTERVAL"][0][:10].strip() else None
    return RinexObservations(path, version, e0, t, sats, all_types, obs, lli, ssi, np.array(rd.flags, np.int8),
                             np.array(rd.clock), header=hdr, events=rd.events, interval=interval)
