"""Two-line element sets: parsing, formatting, and SGP4 through the ``sgp4`` package.

Columns follow the NORAD/CelesTrak definition (1-based, inclusive):

====  ===========  =========================================================
line  columns      field
====  ===========  =========================================================
1     1            line number '1'
1     3-7          catalogue number (Alpha-5 allowed: A0000 = 100000)
1     8            classification
1     10-17        international designator
1     19-32        epoch: 2-digit year, day of year with fraction
1     34-43        ndot/2 [rev/day^2], e.g. " .00000289"
1     45-52        nddot/6 [rev/day^3], implied decimal and exponent " 12345-6"
1     54-61        B* [1/earth radii], same layout
1     63           ephemeris type
1     65-68        element set number
1/2   69           checksum: digits summed, '-' counts 1, modulo 10
2     9-16         inclination [deg]        2  18-25  RAAN [deg]
2     27-33        eccentricity (leading decimal point implied)
2     35-42        argument of perigee [deg] 2  44-51  mean anomaly [deg]
2     53-63        mean motion [rev/day]     2  64-68  revolution number
====  ===========  =========================================================

Every parse error names the line, the columns, the field and what is wrong;
:meth:`TLE.lines` refuses values that do not fit their columns.

>>> t = TLE.from_lines("1 25544U 98067A   04273.50000000  .00016717  00000-0  10270-3 0  9008",
...                    "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391 12345")
>>> t.lines()[1][:20]
'2 25544  51.6416 247'
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from .time import Epoch


class TLEError(ValueError):
    """A malformed or unrepresentable TLE; the message names line, columns and field."""


def checksum(line: str) -> int:
    s = 0
    for ch in line[:68]:
        if ch.isdigit():
            s += int(ch)
        elif ch == "-":
            s += 1
    return s % 10


_ALPHA = "ABCDEFGHJKLMNPQRSTUVWXYZ"      # Alpha-5: I and O are not used


def _parse_satnum(text: str, where: str) -> int:
    t = text.strip()
    if not t:
        raise TLEError(f"{where}: catalogue number is blank")
    if t[0].isalpha():
        if t[0] not in _ALPHA or not t[1:].isdigit() or len(t) != 5:
            raise TLEError(f"{where}: bad Alpha-5 catalogue number {text!r}")
        return (10 + _ALPHA.index(t[0])) * 10000 + int(t[1:])
    if not t.isdigit():
        raise TLEError(f"{where}: catalogue number {text!r} is not a number")
    return int(t)


#: the largest catalogue number a TLE's five columns hold (Alpha-5 "Z9999")
MAX_ALPHA5 = 339999


def _format_satnum(n: int) -> str:
    if n < 0 or n > MAX_ALPHA5:
        raise TLEError(f"catalogue number {n} does not fit columns 3-7 (0..{MAX_ALPHA5} with Alpha-5)")
    if n < 100000:
        return f"{n:05d}"
    return _ALPHA[n // 10000 - 10] + f"{n % 10000:04d}"


def _parse_exp(text: str, where: str) -> float:
    """Implied-decimal exponent field, e.g. ' 12345-6' -> 0.12345e-6."""
    t = text.strip()
    if not t:
        return 0.0
    sign = -1.0 if t[0] == "-" else 1.0
    if t[0] in "+-":
        t = t[1:]
    if len(t) < 2 or t[-2] not in "+-" or not t[:-2].replace(" ", "").isdigit() or not t[-1].isdigit():
        raise TLEError(f"{where}: expected an implied-decimal exponent field like ' 12345-6', got {text!r}")
    mant = int(t[:-2].replace(" ", "0")) / 10 ** len(t[:-2])
    return sign * mant * 10.0 ** int(t[-2:])


def _format_exp(x: float, field: str) -> str:
    """' 12345-6' layout (8 columns); refuses exponents outside -9..9."""
    if x == 0.0:
        return " 00000-0"
    sign = "-" if x < 0 else " "
    ax = abs(x)
    e = int(math.floor(math.log10(ax))) + 1
    mant = int(round(ax / 10.0 ** e * 1e5))
    if mant >= 100000:
        mant //= 10
        e += 1
    if not -9 <= e <= 9:
        raise TLEError(f"{field} = {x:g} does not fit its implied-decimal exponent field (exponent {e} outside -9..9)")
    return f"{sign}{mant:05d}{'-' if e < 0 else '+'}{abs(e)}"


def _num(line, a, b, field, lineno, kind=float, blank_ok=False):
    text = line[a - 1:b]
    where = f"line {lineno}, columns {a}-{b} ({field})"
    if not text.strip():
        if blank_ok:
            return kind(0)
        raise TLEError(f"{where}: field is blank")
    if kind is int and " " in text.strip():
        raise TLEError(f"{where}: {text!r} has a blank between its digits")
    try:
        return kind(text.strip() if kind is int else text)
    except ValueError:
        raise TLEError(f"{where}: {text!r} is not a number") from None


@dataclass(frozen=True)
class TLE:
    """One element set; angles in degrees, mean motion in rev/day, as in the format."""
    satnum: int
    epoch: Epoch
    inclination_deg: float
    raan_deg: float
    eccentricity: float
    argp_deg: float
    mean_anomaly_deg: float
    mean_motion: float                 #: rev/day (Kozai mean motion, SGP4 convention)
    bstar: float = 0.0                 #: 1/earth radii
    ndot: float = 0.0                  #: first derivative of mean motion / 2 [rev/day^2]
    nddot: float = 0.0                 #: second derivative / 6 [rev/day^3]
    classification: str = "U"
    intl_designator: str = ""
    ephemeris_type: int = 0
    element_number: int = 999
    rev_number: int = 0
    name: str | None = None

    # ---------------------------------------------------------------- parsing
    @classmethod
    def from_lines(cls, line1: str, line2: str, name: str | None = None, check: bool = True) -> "TLE":
        l1 = line1.rstrip("\r\n")
        l2 = line2.rstrip("\r\n")
        for k, ln in ((1, l1), (2, l2)):
            if len(ln) != 69:
                raise TLEError(f"line {k}: {len(ln)} characters, a TLE line has 69: {ln!r}")
            if ln[0] != str(k):
                raise TLEError(f"line {k}, column 1 (line number): expected '{k}', got {ln[0]!r}")
            if check:
                if not ln[68].isdigit():
                    raise TLEError(f"line {k}, column 69 (checksum): {ln[68]!r} is not a digit")
                if int(ln[68]) != checksum(ln):
                    raise TLEError(f"line {k}, column 69 (checksum): is {ln[68]}, the line sums to {checksum(ln)}")
        # the checksum counts digits and minus signs only: check the letters and blanks by their columns
        for k, ln, cols in ((1, l1, (1, 8, 17, 32, 43, 52, 61, 63)), (2, l2, (1, 7, 16, 25, 33, 42, 51))):
            for c in cols:
                if ln[c] != " ":
                    raise TLEError(f"line {k}, column {c + 1}: expected a blank separator, got {ln[c]!r}")
        if l1[7] not in "UCS":
            raise TLEError(f"line 1, column 8 (classification): {l1[7]!r} is not U, C or S")
        if not re.fullmatch(r"\d{5}[A-Z]{1,3} *| {8}", l1[9:17]):
            raise TLEError(f"line 1, columns 10-17 (international designator): {l1[9:17]!r} is not YYNNNPPP")
        n1 = _parse_satnum(l1[2:7], "line 1, columns 3-7 (catalogue number)")
        n2 = _parse_satnum(l2[2:7], "line 2, columns 3-7 (catalogue number)")
        if n1 != n2:
            raise TLEError(f"line 2, columns 3-7 (catalogue number): {n2} differs from line 1's {n1}")
        yy = _num(l1, 19, 20, "epoch year", 1, int)
        doy = _num(l1, 21, 32, "epoch day of year", 1)
        if not 1.0 <= doy < 367.0:
            raise TLEError(f"line 1, columns 21-32 (epoch day of year): {doy} outside 1..366")
        year = 1900 + yy if yy >= 57 else 2000 + yy
        epoch = Epoch(f"{year:04d}-01-01T00:00:00", "UTC") + (doy - 1.0) * 86400.0
        ndot_txt = l1[33:43]
        try:
            ndot = float(ndot_txt)
        except ValueError:
            raise TLEError(f"line 1, columns 34-43 (ndot/2): {ndot_txt!r} is not a number") from None
        if abs(ndot) >= 1.0:        # the field is a sign and ".dddddddd": below 1 in magnitude
            raise TLEError(f"line 1, columns 34-43 (ndot/2): {ndot_txt!r} is not of the form ' .dddddddd' "
                           "(|value| < 1)")
        nddot = _parse_exp(l1[44:52], "line 1, columns 45-52 (nddot/6)")
        bstar = _parse_exp(l1[53:61], "line 1, columns 54-61 (B*)")
        eph = _num(l1, 63, 63, "ephemeris type", 1, int, blank_ok=True)
        elnum = _num(l1, 65, 68, "element set number", 1, int, blank_ok=True)
        inc = _num(l2, 9, 16, "inclination", 2)
        raan = _num(l2, 18, 25, "right ascension of the node", 2)
        ecc_txt = l2[26:33]
        if not ecc_txt.replace(" ", "0").isdigit():
            raise TLEError(f"line 2, columns 27-33 (eccentricity): {ecc_txt!r} is not 7 digits")
        ecc = int(ecc_txt.replace(" ", "0")) * 1e-7
        argp = _num(l2, 35, 42, "argument of perigee", 2)
        ma = _num(l2, 44, 51, "mean anomaly", 2)
        mm = _num(l2, 53, 63, "mean motion", 2)
        rev = _num(l2, 64, 68, "revolution number", 2, int, blank_ok=True)
        for val, name_, lo, hi, cols in ((inc, "inclination", 0, 180, "9-16"), (raan, "right ascension of the node", 0, 360, "18-25"),
                                         (argp, "argument of perigee", 0, 360, "35-42"), (ma, "mean anomaly", 0, 360, "44-51")):
            if not lo <= val <= hi:
                raise TLEError(f"line 2, columns {cols} ({name_}): {val} outside {lo}..{hi} deg")
        if mm <= 0:
            raise TLEError(f"line 2, columns 53-63 (mean motion): {mm} must be positive")
        return cls(n1, epoch, inc, raan, ecc, argp, ma, mm, bstar, ndot, nddot, l1[7], l1[9:17].strip(),
                   eph, elnum, rev, name)

    # ---------------------------------------------------------------- formatting
    def lines(self) -> tuple[str, str]:
        """The two 69-character lines with checksums; raises TLEError naming a field that overflows."""
        ep = self.epoch
        y = int(str(ep.iso("UTC"))[:4])
        doy = (ep - Epoch(f"{y:04d}-01-01T00:00:00", "UTC")) / 86400.0 + 1.0
        if round(doy, 8) >= 367.0:
            y, doy = y + 1, doy - (Epoch(f"{y + 1:04d}-01-01T00:00:00") - Epoch(f"{y:04d}-01-01T00:00:00")) / 86400.0
        if not 1957 <= y <= 2056:
            raise TLEError(f"epoch year {y} cannot be written as a 2-digit TLE year (1957..2056)")
        epoch_txt = f"{y % 100:02d}{doy:012.8f}"
        if abs(self.ndot) >= 1.0:
            raise TLEError(f"ndot/2 = {self.ndot} does not fit columns 34-43 (|value| < 1)")
        nd = f"{self.ndot:.8f}"
        nd = (" " + nd[1:]) if nd.startswith("0") else ("-" + nd[2:]) if nd.startswith("-0") else nd
        if self.element_number < 0 or self.element_number > 9999:
            raise TLEError(f"element set number {self.element_number} does not fit columns 65-68")
        if not 0.0 <= self.eccentricity < 1.0:
            raise TLEError(f"eccentricity {self.eccentricity} does not fit columns 27-33 (0 <= e < 1)")
        ecc = int(round(self.eccentricity * 1e7))
        if ecc > 9999999:
            raise TLEError(f"eccentricity {self.eccentricity} rounds to 1.0 in columns 27-33")
        if not 0.0 < self.mean_motion < 100.0:
            raise TLEError(f"mean motion {self.mean_motion} rev/day does not fit columns 53-63 (0 < n < 100)")
        if self.rev_number < 0 or self.rev_number > 99999:
            raise TLEError(f"revolution number {self.rev_number} does not fit columns 64-68")
        if len(self.intl_designator) > 8:
            raise TLEError(f"international designator {self.intl_designator!r} does not fit columns 10-17")

        def ang(x, field):
            x = x % 360.0 if field != "inclination" else x
            txt = f"{x:8.4f}"
            if txt == "360.0000":
                txt = "  0.0000"
            if len(txt) != 8 or not (0 <= x <= 360):
                raise TLEError(f"{field} {x} does not fit its 8 columns")
            return txt
        l1 = (f"1 {_format_satnum(self.satnum)}{self.classification[:1] or 'U'} {self.intl_designator:<8} {epoch_txt} "
              f"{nd:>10} {_format_exp(self.nddot, 'nddot/6')} {_format_exp(self.bstar, 'B*')} "
              f"{self.ephemeris_type:1d} {self.element_number:4d}")
        l2 = (f"2 {_format_satnum(self.satnum)} {ang(self.inclination_deg, 'inclination')} "
              f"{ang(self.raan_deg, 'right ascension of the node')} {ecc:07d} {ang(self.argp_deg, 'argument of perigee')} "
              f"{ang(self.mean_anomaly_deg, 'mean anomaly')} {self.mean_motion:11.8f}{self.rev_number:5d}")
        l1 += str(checksum(l1))
        l2 += str(checksum(l2))
        assert len(l1) == 69 and len(l2) == 69, (l1, l2)
        return l1, l2

    def __str__(self):
        l1, l2 = self.lines()
        return (f"{self.name}\n" if self.name else "") + f"{l1}\n{l2}"

    def with_(self, **kw) -> "TLE":
        return replace(self, **kw)

    def for_sgp4(self) -> "TLE":
        """The element set as SGP4 takes it: the catalogue number plays no part in the propagation, so
        one past Alpha-5 (an OMM's) becomes 0 and the set still has two-line form."""
        return self if self.satnum <= MAX_ALPHA5 else replace(self, satnum=0)

    # ---------------------------------------------------------------- SGP4
    def satrec(self):
        from sgp4.api import Satrec
        l1, l2 = self.for_sgp4().lines()
        s = Satrec.twoline2rv(l1, l2)
        if s.error:
            raise TLEError(f"SGP4 initialisation failed (error {s.error}) for {self.satnum}")
        return s


def read_tle_file(path) -> list[TLE]:
    """Read 2-line or 3-line (with name) element sets; errors name the file line."""
    out = []
    with open(path) as fh:
        lines = [ln.rstrip("\r\n") for ln in fh]
    i = 0
    while i < len(lines):
        if not lines[i].strip():
            i += 1
            continue
        name = None
        if not lines[i].startswith("1 "):
            name = lines[i].strip()
            i += 1
        if i + 1 >= len(lines):
            raise TLEError(f"{path}:{i + 1}: element set is missing its second line")
        try:
            out.append(TLE.from_lines(lines[i], lines[i + 1], name))
        except TLEError as exc:
            raise TLEError(f"{path}:{i + 1}: {exc}") from None
        i += 2
    return out


class SGP4:
    """Vectorised SGP4 for one or more TLEs (sgp4's SatrecArray), outputs in metres.

    ``teme(times)`` -> (r, v) in TEME with shape (n_sat, n_times, 3);
    ``gcrf(times)`` rotates them to GCRF.  ``times`` are Epochs (UTC-based
    Julian dates are passed to sgp4).
    """

    def __init__(self, tles):
        from sgp4.api import SatrecArray
        self.tles = [tles] if isinstance(tles, TLE) else list(tles)
        self._arr = SatrecArray([t.satrec() for t in self.tles])

    def teme(self, times: Epoch):
        times = Epoch(times)
        jd1, jd2 = times.jd("UTC")
        jd1 = np.atleast_1d(np.asarray(jd1, float))
        jd2 = np.atleast_1d(np.asarray(jd2, float))
        err, r, v = self._arr.sgp4(jd1, jd2)
        if np.any(err):
            i, j = np.argwhere(err)[0]
            raise RuntimeError(f"SGP4 error {err[i, j]} for satellite {self.tles[i].satnum} at time index {j} "
                               "(1: eccentricity out of range, 2: mean motion < 0, 6: decayed)")
        return r * 1e3, v * 1e3

    def gcrf(self, times: Epoch):
        from .frames import teme_to_gcrf
        times = Epoch(times)
        r, v = self.teme(times)
        ts = times if times.shape else Epoch(None, _day=np.atleast_1d(times._day), _sec=np.atleast_1d(times._sec))
        out_r, out_v = np.empty_like(r), np.empty_like(v)
        for k in range(r.shape[0]):
            out_r[k], out_v[k] = teme_to_gcrf(ts, r[k], v[k])
        return out_r, out_v
