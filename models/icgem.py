"""The ICGEM file format of spherical-harmonic gravity fields: a strict reader.

Every malformed line is an :class:`ICGEMError` naming the file and the line; the coefficients come
back fully normalised (an ``unnormalized`` file is converted), with the time-variable terms applied
at an epoch when one is given.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ICGEMError", "IcgemData", "parse_icgem", "norm_factor", "MAX_DEGREE"]


class ICGEMError(ValueError):
    """A malformed ICGEM file: the message names file, line and problem."""


@dataclass
class IcgemData:
    header: dict
    C: np.ndarray
    S: np.ndarray
    nmax: int


MAX_DEGREE = 10800          #: the highest degree a field file may declare (memory grows as degree squared)
_COEFF_KEYS = ("gfc", "gfct")
_TIME_KEYS = ("trnd", "dot", "asin", "acos")


def _exponent_digits(token):
    """Digits of a number's exponent (None without one): a truncated '1.23E-0' has fewer than '1.23E-06'."""
    for mark in ("E", "e"):
        if mark in token:
            exp = token.split(mark, 1)[1].lstrip("+-")
            return len(exp)
    return None


def _header_number(header, key, where):
    try:
        value = float(header[key].replace("D", "E").replace("d", "e"))
    except ValueError:
        raise ICGEMError(f"{where}: header value of '{key}' is not a number: {header[key]!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ICGEMError(f"{where}: header value of '{key}' must be positive and finite, got {header[key]!r}")
    return value


def _read_text(path) -> str:
    with open(path, "rb") as fb:
        raw_bytes = fb.read()
    if b"\x00" in raw_bytes:
        raise ICGEMError(f"{path}: binary data (NUL bytes): not an ICGEM text file")
    try:
        return raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        return raw_bytes.decode("latin-1")


def _end_of_head(header, where) -> int:
    """The header's checks at ``end_of_head``; returns max_degree."""
    for key in ("earth_gravity_constant", "radius", "max_degree"):
        if key not in header:
            raise ICGEMError(f"{where}: header ends without '{key}'")
    _header_number(header, "earth_gravity_constant", where)
    _header_number(header, "radius", where)
    try:
        nmax = int(header["max_degree"])
    except ValueError:
        raise ICGEMError(f"{where}: header max_degree is not an integer: {header['max_degree']!r}") from None
    if not 0 <= nmax <= MAX_DEGREE:
        raise ICGEMError(f"{where}: header max_degree {nmax} outside 0..{MAX_DEGREE}")
    return nmax


def _coefficient(parts, key, text, where, header, nmax):
    """(n, m, C, S) of a data line, checked."""
    if key not in _COEFF_KEYS + _TIME_KEYS:
        raise ICGEMError(f"{where}: unknown line key {parts[0]!r}: {text[:80]!r}")
    if len(parts) < 5:
        raise ICGEMError(f"{where}: expected '{key} L M C S ...', got {text[:80]!r}")
    try:
        n, m = int(parts[1]), int(parts[2])
        c, s_ = float(parts[3]), float(parts[4])
        if key == "gfc":
            for extra in parts[5:]:             # the sigmas
                float(extra)
    except ValueError:
        raise ICGEMError(f"{where}: a field is not a number: {text[:80]!r}") from None
    if not (0 <= m <= n):
        raise ICGEMError(f"{where}: order {m} not in 0..degree {n}: {text[:80]!r}")
    if n > nmax:
        raise ICGEMError(f"{where}: degree {n} above max_degree {nmax} of the header")
    if not (math.isfinite(c) and math.isfinite(s_)):
        raise ICGEMError(f"{where}: non-finite coefficient: {text[:80]!r}")
    if n >= 1 and max(abs(c), abs(s_)) > 1.0 and header.get("norm", "fully_normalized").lower() == "fully_normalized":
        raise ICGEMError(f"{where}: |coefficient| > 1 cannot be a fully normalised Stokes coefficient: {text[:80]!r}")
    if n == 0 and key in _COEFF_KEYS and abs(c - 1.0) > 1e-9:
        raise ICGEMError(f"{where}: C(0, 0) must be 1 (the central term is GM itself), got {parts[3]}")
    return n, m, c, s_


class _Lines:
    """The data lines read so far: the coefficients, the time-variable terms, the file's line format."""

    def __init__(self):
        self.coeffs = {}                # (n, m) -> (C, S, line number)
        self.timevar = []
        self.width = None               # fields of the first coefficient line
        self.exp_digits = None

    def add(self, parts, key, text, where, lineno, n, m, c, s_):
        if key not in _COEFF_KEYS:
            self.timevar.append((key, n, m, c, s_, parts))
            return
        if self.width is None:
            self.width = len(parts)
            self.exp_digits = _exponent_digits(parts[3])
        elif len(parts) < self.width:
            raise ICGEMError(f"{where}: {len(parts)} fields where the file's coefficient lines have {self.width} "
                             f"(truncated line?): {text[:80]!r}")
        if self.exp_digits is not None and any(_exponent_digits(tok) != self.exp_digits for tok in parts[3:5]):
            raise ICGEMError(f"{where}: a number is cut short (the file writes exponents of {self.exp_digits} "
                             f"digits): {text[:80]!r}")
        if m == 0 and s_ != 0.0:
            raise ICGEMError(f"{where}: S({n}, 0) must be zero (columns swapped?): {text[:80]!r}")
        if (n, m) in self.coeffs:
            raise ICGEMError(f"{where}: coefficient ({n}, {m}) given twice (first on line {self.coeffs[(n, m)][2]})")
        self.coeffs[(n, m)] = (c, s_, lineno)


def _assemble(path, lines: _Lines, nmax, zero_fill):
    coeffs = lines.coeffs
    if not coeffs:
        raise ICGEMError(f"{path}: no coefficient lines (gfc/gfct) after the header")
    top = max(n for n, _ in coeffs)
    if top < nmax and not zero_fill:
        raise ICGEMError(f"{path}: header max_degree {nmax} but coefficients only to degree {top} "
                         f"(pass zero_fill=True to read the missing ones as zero)")
    missing = [(n, m) for n in range(2, nmax + 1) for m in range(n + 1) if (n, m) not in coeffs]
    if missing and not zero_fill:
        shown = ", ".join(f"({n}, {m})" for n, m in missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise ICGEMError(f"{path}: {len(missing)} coefficients missing below degree {nmax}: {shown} "
                         f"(pass zero_fill=True to read them as zero)")
    C = np.zeros((nmax + 1, nmax + 1))
    S = np.zeros((nmax + 1, nmax + 1))
    if (0, 0) not in coeffs:
        C[0, 0] = 1.0
    for (n, m), (c, s_, _ln) in coeffs.items():
        C[n, m], S[n, m] = c, s_
    return C, S


def _time_variable(C, S, timevar, epoch_year):
    """The time-variable terms at ``epoch_year``, relative to the gfct reference epoch (in years)."""
    for key, n, m, c, s_, parts in timevar:
        if key in ("trnd", "dot"):
            ref = _gfct_year(parts, 7)
            C[n, m] += c * (epoch_year - ref) if ref is not None else 0.0
            S[n, m] += s_ * (epoch_year - ref) if ref is not None else 0.0
        else:
            period = float(parts[-1])
            ph = 2 * np.pi * epoch_year / period
            f = np.sin(ph) if key == "asin" else np.cos(ph)
            C[n, m] += c * f
            S[n, m] += s_ * f


def _normalised(C, S, header, nmax, path):
    norm = header.get("norm", "fully_normalized").lower()
    if norm == "unnormalized":
        for n in range(nmax + 1):
            for m in range(n + 1):
                f = norm_factor(n, m)
                C[n, m] /= f
                S[n, m] /= f
    elif norm != "fully_normalized":
        raise ICGEMError(f"{path}: unsupported norm {norm!r}")


def parse_icgem(path: Path, epoch_year: float | None, zero_fill: bool = False) -> IcgemData:
    """Read an ICGEM file; every malformed line is an ICGEMError naming the file and the line.

    Refused: a header without GM, radius or max_degree (or with non-finite or non-positive values, or a
    max_degree above :data:`MAX_DEGREE`); unknown line keys; non-numeric or non-finite fields; a line
    with fewer fields than the first coefficient line, or a number cut short (an exponent with fewer
    digits than the file's); a duplicated (n, m); an order above the degree or a degree above the
    header's; and coefficients missing below the highest degree present, unless ``zero_fill``."""
    header: dict[str, str] = {}
    in_head, nmax, lines = True, None, _Lines()
    for lineno, line in enumerate(_read_text(path).splitlines(), 1):
        text = line.strip()
        if not text:
            continue
        where = f"{path}:{lineno}"
        if in_head:
            if text.startswith("end_of_head"):
                in_head = False
                nmax = _end_of_head(header, where)
                continue
            parts = text.split()
            if len(parts) >= 2:
                header[parts[0].lower()] = parts[1]
            continue
        parts = text.split()
        key = parts[0].lower()
        # Fortran double-precision exponents (1.0D-06) in the numeric fields only
        parts = parts[:1] + [q.replace("D", "E").replace("d", "e") for q in parts[1:]]
        lines.add(parts, key, text, where, lineno, *_coefficient(parts, key, text, where, header, nmax))
    if in_head:
        raise ICGEMError(f"{path}: no 'end_of_head' line: not an ICGEM file")
    C, S = _assemble(path, lines, nmax, zero_fill)
    if epoch_year is not None:
        _time_variable(C, S, lines.timevar, epoch_year)
    _normalised(C, S, header, nmax, path)
    return IcgemData(header, C, S, nmax)


def _gfct_year(parts, idx):
    try:
        t = parts[idx]
        return int(t[:4]) + (int(t[4:6]) - 1) / 12.0
    except (IndexError, ValueError):
        return None


def norm_factor(n, m):
    """N_nm with P_bar = N_nm P (P unnormalised, no Condon-Shortley phase)."""
    return math.sqrt((2 - (m == 0)) * (2 * n + 1) * math.exp(math.lgamma(n - m + 1) - math.lgamma(n + m + 1)))
