"""A container for mixed measurements, saved and loaded without loss.

Columns (one row per scalar observation):

=======  ======================================================================
t        receive time, seconds past ``epoch`` (TAI-uniform)
kind     'gps_code', 'gps_phase', 'nav_x'..'nav_vz', 'slr_range', 'isl_range',
         'isl_range_rate', 'kband_range', 'owd_range_rate' (plus '_A'/'_B' one-way)
value    observed value [m or m/s]
sigma    a-priori standard deviation [m or m/s]
sat      receiving / tracked satellite
other    transmitter PRN ('G05'), SLR station code ('7090') or the other satellite
arc      phase-ambiguity arc, SLR pass or link arc number (-1: none)
flag     bits: 1 simulated gross error (truth bookkeeping), 2 start of an arc after a
         cycle slip, 4 edited by an estimator
=======  ======================================================================

CSV keeps full float precision (``repr``); Parquet keeps dtypes and the epoch in
its metadata; CCSDS TDM (KVN) is written for the range-like kinds.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from models.files import atomic_write, atomic_write_text, creation_date, decimals, end_line, end_row_count
from models.time import Epoch

KINDS = ("gps_code", "gps_phase", "nav_x", "nav_y", "nav_z", "nav_vx", "nav_vy", "nav_vz", "slr_range",
         "isl_range", "isl_range_rate", "kband_range", "owd_range_rate", "owd_range_rate_A", "owd_range_rate_B")
COLUMNS = ("t", "kind", "value", "sigma", "sat", "other", "arc", "flag")
FLAG_OUTLIER, FLAG_SLIP, FLAG_EDITED = 1, 2, 4


class MeasurementError(ValueError):
    """A malformed measurement file or request; the message names file, line and column."""


class Measurements:
    def __init__(self, epoch: Epoch, t=(), kind=(), value=(), sigma=(), sat=(), other=(), arc=(), flag=(), meta=None):
        self.epoch = Epoch(epoch)
        n = len(t)
        self.t = np.asarray(t, float).reshape(n)
        self.kind = np.asarray(kind, dtype=object).reshape(n)
        self.value = np.asarray(value, float).reshape(n)
        self.sigma = np.asarray(sigma, float).reshape(n)
        self.sat = np.asarray(sat, dtype=object).reshape(n)
        self.other = np.asarray(other, dtype=object).reshape(n)
        self.arc = np.asarray(arc if len(arc) else np.full(n, -1), np.int64).reshape(n)
        self.flag = np.asarray(flag if len(flag) else np.zeros(n), np.int64).reshape(n)
        self.meta = dict(meta or {})
        bad = set(self.kind) - set(KINDS)
        if bad:
            raise MeasurementError(f"unknown measurement kinds {sorted(bad)}; known: {', '.join(KINDS)}")

    def __len__(self):
        return self.t.size

    def validate(self, source="measurements", lines=None):
        """Refuse rows that cannot be right, naming the row (or the file line when ``lines`` maps rows to
        lines): a non-finite time or value, a sigma that is not positive and finite, an arc below -1,
        and duplicated rows (same time, kind, satellite and transmitter/station)."""
        def where(i):
            return f"{source}:{lines[i]}" if lines is not None else f"{source}: row {i}"
        for name, arr in (("t", self.t), ("value", self.value)):
            bad = np.nonzero(~np.isfinite(arr))[0]
            if bad.size:
                raise MeasurementError(f"{where(bad[0])}: column '{name}' is not finite ({arr[bad[0]]!r})")
        for name, arr, limit in (("t", self.t, 1e10), ("value", self.value, 1e12)):
            bad = np.nonzero(np.abs(arr) > limit)[0]
            if bad.size:
                raise MeasurementError(f"{where(bad[0])}: column '{name}' = {arr[bad[0]]!r} is beyond {limit:g}: "
                                       "not a tracking measurement")
        bad = np.nonzero(~(np.isfinite(self.sigma) & (self.sigma > 0)))[0]
        if bad.size:
            raise MeasurementError(f"{where(bad[0])}: sigma must be positive and finite, got {self.sigma[bad[0]]!r}")
        bad = np.nonzero(self.sigma > 1e4)[0]
        if bad.size:
            raise MeasurementError(f"{where(bad[0])}: sigma {self.sigma[bad[0]]!r} is above 10 km: not a tracking "
                                   "measurement's sigma (columns swapped?)")
        bad = np.nonzero(self.arc < -1)[0]
        if bad.size:
            raise MeasurementError(f"{where(bad[0])}: arc must be -1 (none) or a number >= 0, got {self.arc[bad[0]]}")
        bad = np.nonzero(self.flag < 0)[0]
        if bad.size:
            raise MeasurementError(f"{where(bad[0])}: flag must be a bit set >= 0, got {self.flag[bad[0]]}")
        gps = np.isin(self.kind, ("gps_code", "gps_phase"))
        for i in np.nonzero(gps)[0]:
            o = str(self.other[i])
            if not (len(o) == 3 and o[0] in "GREC" and o[1:].isdigit()):
                raise MeasurementError(f"{where(i)}: transmitter {o!r} of a GPS measurement is not a PRN like 'G05'")
        seen = {}
        for i, key in enumerate(zip(np.round(self.t, 9), self.kind, self.sat, self.other)):
            j = seen.setdefault(key, i)
            if j != i:
                first = f"line {lines[j]}" if lines is not None else f"row {j}"
                raise MeasurementError(f"{where(i)}: duplicates {first} (same time, kind, satellite and "
                                       f"{'station' if key[1] == 'slr_range' else 'transmitter'})")
        return self

    def __repr__(self):
        kinds = {k: int(np.sum(self.kind == k)) for k in dict.fromkeys(self.kind)}
        return f"Measurements({len(self)} rows since {self.epoch.iso('UTC')}: {kinds})"

    # ------------------------------------------------------------ selection
    def subset(self, mask) -> "Measurements":
        m = np.asarray(mask)
        return Measurements(self.epoch, self.t[m], self.kind[m], self.value[m], self.sigma[m], self.sat[m],
                            self.other[m], self.arc[m], self.flag[m], self.meta)

    def rebased(self, offset: float, sigma=None) -> "Measurements":
        """The same rows referred to the epoch ``offset`` s later (t - offset); ``sigma``: new sigmas."""
        return Measurements(self.epoch + offset, self.t - offset, self.kind, self.value,
                            self.sigma if sigma is None else sigma, self.sat, self.other, self.arc, self.flag,
                            self.meta)

    def select(self, kind=None, sat=None, other=None) -> "Measurements":
        m = np.ones(len(self), bool)
        for col, val in (("kind", kind), ("sat", sat), ("other", other)):
            if val is not None:
                vals = [val] if isinstance(val, str) else list(val)
                m &= np.isin(getattr(self, col), vals)
        return self.subset(m)

    def sorted(self) -> "Measurements":
        order = np.lexsort((self.other.astype(str), self.kind.astype(str), self.t))
        return self.subset(order)

    @staticmethod
    def concat(parts) -> "Measurements":
        parts = [p for p in parts if p is not None]
        if not parts:
            raise MeasurementError("nothing to concatenate")
        e = parts[0].epoch
        for p in parts[1:]:
            if p.epoch - e != 0.0:
                raise MeasurementError("cannot concatenate measurements with different epochs")
        cat = {c: np.concatenate([getattr(p, c) for p in parts]) for c in COLUMNS}
        meta = {}
        for p in parts:
            meta.update(p.meta)
        return Measurements(e, **cat, meta=meta)

    def __eq__(self, other):
        return (isinstance(other, Measurements) and self.epoch - other.epoch == 0.0 and len(self) == len(other)
                and all(np.array_equal(getattr(self, c), getattr(other, c)) for c in COLUMNS))

    # ------------------------------------------------------------ CSV
    def to_csv(self, path):
        lines = [f"# odkit measurements; epoch {self.epoch.iso('TAI', 9)} TAI; t = seconds past the epoch",
                 "# meta " + json.dumps(self.meta, default=str), ",".join(COLUMNS)]
        for i in range(len(self)):
            lines.append(f"{float(self.t[i])!r},{self.kind[i]},{float(self.value[i])!r},{float(self.sigma[i])!r},"
                         f"{self.sat[i]},{self.other[i]},{int(self.arc[i])},{int(self.flag[i])}")
        lines.append(end_line(len(self)))
        atomic_write_text(path, "\n".join(lines) + "\n")

    @classmethod
    def from_csv(cls, path) -> "Measurements":
        epoch = None
        meta = {}
        cols = {c: [] for c in COLUMNS}
        header = None
        rows_at = []
        try:
            text = Path(path).read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise MeasurementError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
        if "\x00" in text:
            raise MeasurementError(f"{path}: binary data (NUL bytes): not a measurement CSV file")
        end_rows = None
        blank = None
        for lineno, line in enumerate(text.splitlines(), 1):
            s = line.rstrip("\n")
            if end_rows is not None and s.strip():
                raise MeasurementError(f"{path}:{lineno}: data after the '# end' line")
            try:
                count = end_row_count(s, f"{path}:{lineno}")
            except ValueError as exc:
                raise MeasurementError(str(exc)) from None
            if count is not None:
                end_rows = count
                continue
            if not s.strip():
                blank = blank or lineno
                continue
            if blank is not None and header is not None:
                raise MeasurementError(f"{path}:{blank}: blank line inside the data")
            if s.startswith("# odkit measurements; epoch "):
                epoch = Epoch(s.split("epoch ")[1].split(" TAI")[0], "TAI")
                continue
            if s.startswith("# meta "):
                meta = json.loads(s[7:])
                continue
            if s.startswith("#") or not s.strip():
                continue
            parts = s.split(",")
            if header is None:
                missing = [c for c in COLUMNS if c not in parts]
                if missing:
                    raise MeasurementError(f"{path}:{lineno}: missing columns {missing}")
                header = [parts.index(c) for c in COLUMNS]
                continue
            if len(parts) < len(COLUMNS):
                raise MeasurementError(f"{path}:{lineno}: {len(parts)} fields, expected {len(COLUMNS)}")
            for c, j in zip(COLUMNS, header):
                v = parts[j]
                if c in ("t", "value", "sigma", "arc", "flag"):
                    try:
                        v = float(v) if c in ("t", "value", "sigma") else int(v)
                    except ValueError:
                        raise MeasurementError(f"{path}:{lineno}: column '{c}' is not numeric: {v!r}") from None
                    if c in ("arc", "flag") and abs(v) > 2 ** 62:
                        raise MeasurementError(f"{path}:{lineno}: column '{c}' is out of range: {v!r}")
                elif c == "kind" and v not in KINDS:
                    raise MeasurementError(f"{path}:{lineno}: unknown measurement kind {v!r}")
                cols[c].append(v)
            rows_at.append(lineno)
        if epoch is None:
            raise MeasurementError(f"{path}: no '# odkit measurements; epoch ...' header line")
        try:
            out = cls(epoch, **cols, meta=meta)
        except MeasurementError as exc:
            raise MeasurementError(f"{path}: {exc}") from None
        out.validate(str(path), rows_at)
        if end_rows is None:
            raise MeasurementError(f"{path}: no '# end: N rows' line at the end (truncated file?)")
        if end_rows != len(rows_at):
            raise MeasurementError(f"{path}: {len(rows_at)} rows, but its end line says {end_rows} (lines lost?)")
        return out

    # ------------------------------------------------------------ Parquet
    def to_parquet(self, path):
        import pyarrow as pa
        import pyarrow.parquet as pq
        table = pa.table({"t": self.t, "kind": self.kind.astype(str), "value": self.value, "sigma": self.sigma,
                          "sat": self.sat.astype(str), "other": self.other.astype(str), "arc": self.arc,
                          "flag": self.flag})
        table = table.replace_schema_metadata({"epoch_tai": self.epoch.iso("TAI", 9), "meta": json.dumps(self.meta, default=str)})
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))

    @classmethod
    def from_parquet(cls, path) -> "Measurements":
        import pyarrow.parquet as pq
        table = pq.read_table(path)
        md = table.schema.metadata or {}
        if b"epoch_tai" not in md:
            raise MeasurementError(f"{path}: Parquet file has no 'epoch_tai' metadata")
        missing = [c for c in COLUMNS if c not in table.column_names]
        if missing:
            raise MeasurementError(f"{path}: missing columns {missing}")
        d = {c: table.column(c).to_numpy(zero_copy_only=False) for c in COLUMNS}
        try:
            out = cls(Epoch(md[b"epoch_tai"].decode(), "TAI"), **d, meta=json.loads(md.get(b"meta", b"{}")))
        except (MeasurementError, ValueError, TypeError) as exc:
            raise MeasurementError(f"{path}: {exc}") from None
        return out.validate(str(path))

    # ------------------------------------------------------------ CCSDS TDM (range-like kinds)
    _TDM_KEYWORD = {"slr_range": "RANGE", "isl_range": "RANGE", "kband_range": "RANGE",
                    "isl_range_rate": "DOPPLER_INSTANTANEOUS", "owd_range_rate": "DOPPLER_INTEGRATED"}

    def to_tdm(self, path, originator="odkit"):
        """One TDM segment per (kind, sat, other); range in km, range-rate in km/s, TAI time tags."""
        out = ["CCSDS_TDM_VERS = 2.0", f"CREATION_DATE = {creation_date()}", f"ORIGINATOR = {originator}", ""]
        m = self.subset(np.isin(self.kind, list(self._TDM_KEYWORD)))
        if not len(m):
            raise MeasurementError("no measurement kind that a TDM can hold (ranges and range-rates)")
        keys = dict.fromkeys(zip(m.kind, m.sat, m.other))
        for kind, sat, other in keys:
            sel = (m.kind == kind) & (m.sat == sat) & (m.other == other)
            out += ["META_START", f"COMMENT odkit kind {kind}", "TIME_SYSTEM = TAI", f"PARTICIPANT_1 = {other}",
                    f"PARTICIPANT_2 = {sat}", "MODE = SEQUENTIAL", "PATH = 1,2,1" if kind == "slr_range" else "PATH = 1,2",
                    "RANGE_UNITS = km", "META_STOP", "DATA_START"]
            times = (m.epoch + m.t[sel]).iso("TAI", 9)
            for ti, v in zip(np.atleast_1d(times), m.value[sel]):
                out.append(f"{self._TDM_KEYWORD[kind]} = {ti} {float(v) / 1e3:.12f}")     # km, km/s to 1e-12
            out += ["DATA_STOP", ""]
        atomic_write_text(path, "\n".join(out))

    @classmethod
    def from_tdm(cls, path, epoch: Epoch, sigma: float = 0.0) -> "Measurements":
        """Read a TDM written by :meth:`to_tdm`; ``sigma`` (> 0) is given to every row (a TDM holds none)."""
        rows = {c: [] for c in COLUMNS}
        lines = []
        places = None
        kind = sat = other = None
        with open(path) as fh:
            for lineno, line in enumerate(fh, 1):
                s = line.strip()
                if s.startswith("COMMENT odkit kind"):
                    kind = s.split()[-1]
                elif s.startswith("PARTICIPANT_1"):
                    other = s.split("=")[1].strip()
                elif s.startswith("PARTICIPANT_2"):
                    sat = s.split("=")[1].strip()
                elif s.startswith(("RANGE =", "DOPPLER_INSTANTANEOUS =", "DOPPLER_INTEGRATED =")):
                    try:
                        _, rhs = s.split("=", 1)
                        ts, val = rhs.split()
                        t = Epoch(ts, "TAI") - epoch
                        v = float(val) * 1e3
                    except (ValueError, TypeError) as exc:
                        raise MeasurementError(f"{path}:{lineno}: bad data line {s!r}: {exc}") from None
                    digits = decimals(val)
                    if not lines:
                        places = digits
                    elif digits != places:
                        raise MeasurementError(f"{path}:{lineno}: a value with other decimals than the lines above "
                                               f"(cut short?): {s!r}")
                    if kind is None:
                        kind = "slr_range" if s.startswith("RANGE") else "isl_range_rate"
                    for c, x in zip(COLUMNS, (t, kind, v, sigma, sat, other, -1, 0)):
                        rows[c].append(x)
                    lines.append(lineno)
        if not (sigma > 0 and np.isfinite(sigma)):
            raise MeasurementError(f"{path}: a TDM holds no sigmas: give sigma > 0 (got {sigma!r})")
        try:
            out = cls(epoch, **rows)
        except MeasurementError as exc:
            raise MeasurementError(f"{path}: {exc}") from None
        return out.validate(str(path), lines)
