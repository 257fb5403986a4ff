"""The ephemeris files the studies write and read: CSV, CCSDS OEM and Parquet.

* CSV (``write_ephemeris_csv``): utc, t_s and the GCRF state in SI units, ended by a row count;
* CCSDS OEM 2.0 in KVN (``write_oem``): GCRF, UTC, km and km/s;
* Parquet (``write_ephemeris_parquet``): t, state and acceleration per row, compact, with metadata.

Each is written atomically; each reader refuses a damaged file naming the line (or the file).
"""
from __future__ import annotations

import datetime as _dt

import numpy as np

from models.files import atomic_write, atomic_write_text, decimals, end_line, end_row_count
from models.time import Epoch

__all__ = ["write_ephemeris_csv", "read_ephemeris_csv", "write_oem", "read_oem", "iso_many", "write_ephemeris_parquet",
           "read_ephemeris_parquet", "write_parquet_columns", "EPHEMERIS_COLUMNS"]


def write_ephemeris_csv(path, epoch0: Epoch, t, states, name: str):
    """Columns: utc (ISO), t_s (past the job epoch), x..vz GCRF [m, m/s]."""
    utc = (epoch0 + np.asarray(t, float)).iso("UTC", 3)
    lines = [f"# ephemeris of {name}, GCRF, SI units; t_s = seconds past {epoch0.iso('UTC')} UTC",
             "utc,t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s"]
    for u, ti, s in zip(np.atleast_1d(utc), t, states):
        lines.append(f"{u},{ti:.3f}," + ",".join(f"{x:.6f}" for x in s[:3]) + "," + ",".join(f"{x:.9f}" for x in s[3:6]))
    lines.append(end_line(len(lines) - 2))
    atomic_write_text(path, "\n".join(lines) + "\n")


def _check_rows(path, lines, t, decimals):
    """Strictly increasing times, finite values, and each column written with the decimals of its first
    row (a number cut short at the end of a line would change silently otherwise)."""
    for k in range(1, len(t)):
        if not t[k] > t[k - 1]:
            raise ValueError(f"{path}:{lines[k]}: time {t[k]!r} does not follow {t[k - 1]!r} (duplicated or "
                             "swapped lines?)")
    for k, row in enumerate(decimals):
        if row != decimals[0]:
            raise ValueError(f"{path}:{lines[k]}: a number has other decimals than the same column above "
                             "(cut short?)")


def read_ephemeris_csv(path):
    """(t_s, states) from a file written by :func:`write_ephemeris_csv`; errors name the line."""
    t, x, at, dec = [], [], [], []
    end_rows = None
    with open(path, errors="strict") as fh:
        header = None
        try:
            lines = list(enumerate(fh, 1))
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    for lineno, line in lines:
        count = end_row_count(line, f"{path}:{lineno}")
        if count is not None:
            end_rows = count
            continue
        if line.startswith("#") or not line.strip():
            continue
        if header is None:
            header = line.strip().split(",")
            need = ["t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"]
            missing = [c for c in need if c not in header]
            if missing:
                raise ValueError(f"{path}:{lineno}: missing columns {missing}")
            idx = [header.index(c) for c in need]
            continue
        parts = line.strip().split(",")
        try:
            vals = [float(parts[i]) for i in idx]
        except (ValueError, IndexError):
            raise ValueError(f"{path}:{lineno}: non-numeric or missing field in {line.strip()!r}") from None
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"{path}:{lineno}: non-finite value in {line.strip()!r}")
        t.append(vals[0])
        x.append(vals[1:])
        at.append(lineno)
        dec.append(tuple(decimals(parts[i]) for i in idx))
    ours = bool(lines) and lines[0][1].startswith("# ephemeris of")
    if ours and end_rows is None:
        raise ValueError(f"{path}: no '# end: N rows' line at the end (truncated file?)")
    if end_rows is not None and end_rows != len(t):
        raise ValueError(f"{path}: {len(t)} rows, but its end line says {end_rows} (lines lost?)")
    _check_rows(path, at, t, dec)
    return np.array(t), np.array(x)


def iso_many(epoch0: Epoch, t, digits: int = 3):
    """ISO UTC strings of epoch0 + t for many times: the calendar date once per day, the time of day by
    integer arithmetic (the same strings as ``Epoch.iso``; a time that rounds up to midnight or falls in
    a leap second goes through ``Epoch.iso``)."""
    t = np.atleast_1d(np.asarray(t, float))
    ep = epoch0 + t
    day, sec = ep._in_scale("UTC")
    day = np.atleast_1d(day)
    unit = 10 ** digits
    ticks = np.round(np.atleast_1d(sec) * unit).astype(np.int64)
    dates = {}
    out = []
    for k, (d, q) in enumerate(zip(day.tolist(), ticks.tolist())):
        if q >= 86400 * unit:
            out.append((epoch0 + float(t[k])).iso("UTC", digits))
            continue
        txt = dates.get(d)
        if txt is None:
            txt = dates[d] = (epoch0 + float(t[k]) - float(sec[k])).iso("UTC", 0)[:10]
        whole, frac = divmod(q, unit)
        h, rem = divmod(whole, 3600)
        mi, se = divmod(rem, 60)
        out.append(f"{txt}T{h:02d}:{mi:02d}:{se:02d}" + (f".{frac:0{digits}d}" if digits else ""))
    return out


def write_oem(path, epoch0: Epoch, t, states, name: str, object_id: str | None = None, originator: str = "odkit",
              comments=()):
    """CCSDS OEM 2.0 (KVN), GCRF, UTC, km and km/s; ``comments``: COMMENT lines of the metadata."""
    utc = iso_many(epoch0, t, 3)
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
    out = ["CCSDS_OEM_VERS = 2.0", f"CREATION_DATE = {now}", f"ORIGINATOR = {originator}", "",
           "META_START", f"OBJECT_NAME = {name}", f"OBJECT_ID = {object_id or name}", "CENTER_NAME = EARTH",
           "REF_FRAME = GCRF", "TIME_SYSTEM = UTC", f"START_TIME = {utc[0]}", f"STOP_TIME = {utc[-1]}",
           "META_STOP", ""]
    out[6:6] = [f"COMMENT {c}" for c in comments]
    for u, s in zip(utc, states):
        out.append(f"{u} " + " ".join(f"{x / 1e3:.9f}" for x in s[:3]) + " " + " ".join(f"{x / 1e3:.12f}" for x in s[3:6]))
    atomic_write_text(path, "\n".join(out) + "\n")


def read_oem(path):
    """(epochs (Epoch array, UTC), states [m, m/s]) from a KVN OEM with UTC time system and GCRF frame."""
    times, states, at, dec = [], [], [], []
    meta = {}
    in_meta = False
    with open(path) as fh:
        for lineno, line in enumerate(fh, 1):
            s = line.strip()
            if not s or s.startswith("COMMENT"):
                continue
            if s == "META_START":
                in_meta = True
                continue
            if s == "META_STOP":
                in_meta = False
                continue
            if "=" in s:
                k, v = (x.strip() for x in s.split("=", 1))
                if in_meta:
                    meta[k] = v
                continue
            parts = s.split()
            if len(parts) < 7:
                raise ValueError(f"{path}:{lineno}: expected epoch and 6 numbers, got {s!r}")
            try:
                row = [float(x) * 1e3 for x in parts[1:7]]
            except ValueError:
                raise ValueError(f"{path}:{lineno}: non-numeric state in {s!r}") from None
            if not np.all(np.isfinite(row)):
                raise ValueError(f"{path}:{lineno}: non-finite state in {s!r}")
            states.append(row)
            times.append(parts[0])
            at.append(lineno)
            dec.append(tuple(decimals(x) for x in parts[1:7]))
    if meta.get("TIME_SYSTEM", "UTC") != "UTC" or meta.get("REF_FRAME", "GCRF") not in ("GCRF", "ICRF", "EME2000"):
        raise ValueError(f"{path}: only UTC time system and GCRF/EME2000 frames are read (got {meta})")
    if not times:
        raise ValueError(f"{path}: no ephemeris data lines")
    try:
        epochs = Epoch(times, "UTC")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: an epoch is not a valid UTC time: {exc}") from None
    _check_rows(path, at, np.asarray(epochs - epochs[0], float), dec)
    return epochs, np.array(states), meta


EPHEMERIS_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "ax_m_s2", "ay_m_s2", "az_m_s2")


def write_ephemeris_parquet(path, t, states, accelerations, metadata: dict):
    """A compact columnar ephemeris (Parquet, zstd): t_s, GCRF state [m, m/s] and acceleration [m/s^2] per row;
    ``metadata`` (str -> str: epoch, frame, field, ...) in the file's schema.  Written atomically."""
    cols = [np.asarray(t, float)] + [states[:, i] for i in range(6)] + [accelerations[:, i] for i in range(3)]
    write_parquet_columns(path, dict(zip(EPHEMERIS_COLUMNS, cols)), metadata)


def write_parquet_columns(path, columns: dict, metadata: dict):
    """Named columns (name -> array) as a Parquet file (zstd) with str -> str ``metadata``, written atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.table(columns).replace_schema_metadata({str(k): str(v) for k, v in metadata.items()})
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


def read_ephemeris_parquet(path):
    """(t, states (n, 6), accelerations (n, 3), metadata) from :func:`write_ephemeris_parquet`'s file;
    a file without those columns or with non-finite values is an error naming the file."""
    import pyarrow.parquet as pq
    try:
        table = pq.read_table(path)
    except Exception as exc:                                   # noqa: BLE001 - re-raised with the file named
        raise ValueError(f"{path}: not a readable Parquet ephemeris ({exc})") from None
    missing = [c for c in EPHEMERIS_COLUMNS if c not in table.column_names]
    if missing:
        raise ValueError(f"{path}: missing ephemeris columns {missing}")
    cols = [table.column(c).to_numpy() for c in EPHEMERIS_COLUMNS]
    data = np.column_stack(cols).astype(float)
    bad = ~np.all(np.isfinite(data), axis=1)
    if bad.any():
        raise ValueError(f"{path}: row {int(np.argmax(bad))} holds a non-finite value")
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    return data[:, 0], data[:, 1:7], data[:, 7:10], meta
