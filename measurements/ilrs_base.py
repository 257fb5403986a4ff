"""What the ILRS readers share: their error, and the checked number and date of a record field."""
from __future__ import annotations

import math

from models.time import Epoch

from .container import MeasurementError

__all__ = ["IlrsFormatError", "number", "calendar_date", "read_lines"]


class IlrsFormatError(MeasurementError):
    """A malformed ILRS file: the message names the file and the line."""


def read_lines(path) -> list:
    """The lines of a text file; a file that is not UTF-8 text is refused naming the byte."""
    try:
        return path.read_text(errors="strict").splitlines()
    except UnicodeDecodeError as exc:
        raise IlrsFormatError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None


def number(tok, path, lineno, what, integer=False, na_ok=False):
    if na_ok and tok.lower() in ("na", "nan", "-1.0e+30"):
        return math.nan
    try:
        v = int(tok) if integer else float(tok)
    except ValueError:
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not a number ({tok!r})") from None
    if not integer and not math.isfinite(v):
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not finite ({tok!r})")
    return v


def calendar_date(tokens, path, lineno, what):
    y, mo, d, h, mi, s = (number(t, path, lineno, what, integer=True) for t in tokens)
    if not (1960 <= y <= 2100 and 1 <= mo <= 12 and 1 <= d <= 31 and 0 <= h <= 23 and 0 <= mi <= 59 and 0 <= s <= 60):
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not a date ({' '.join(tokens)})")
    try:
        return Epoch(f"{y:04d}-{mo:02d}-{d:02d}T{h:02d}:{mi:02d}:{min(s, 59):02d}")
    except Exception:                                      # noqa: BLE001 - named below
        raise IlrsFormatError(f"{path}:{lineno}: {what} is not a date ({' '.join(tokens)})") from None


