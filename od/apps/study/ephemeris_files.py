"""The ephemeris files the studies write and read: CSV, CCSDS OEM and Parquet.

* CSV (``write_ephemeris_csv``): utc, t_s and the GCRF state in SI units, ended by a row count;
* CCSDS OEM 2.0 in KVN (``write_oem``): GCRF, UTC, km and km/s;
* Parquet (``write_ephemeris_parquet``): t, state and acceleration per row, compact, with metadata.

Each is written atomically; each reader refuses a damaged file naming the line (or the file).
"""
from __future__ import annotations

import datetime as _dt

from pathlib import Path

import numpy as np

from models.files import atomic_write, atomic_write_text, creation_date, decimals, end_line, end_row_count
from measurements.ilrs_base import number
from models.time import Epoch

__all__ = ["write_ephemeris_csv", "read_ephemeris_csv", "read_ephemeris_table", "write_oem", "read_oem", "epoch_covariance", "iso_many", "write_ephemeris_parquet",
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


TIME_COLUMNS = ("utc", "time_utc", "epoch", "epoch_utc", "date", "time")
_STATE_COLUMNS = {"m": ("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"),
                  "km": ("x_km", "y_km", "z_km", "vx_km_s", "vy_km_s", "vz_km_s")}


def _utc_text(text: str) -> str:
    """An ISO UTC time, or GMAT's 'UTCGregorian' form ('01 Jan 2000 11:59:28.000'), as ISO."""
    t = text.strip().strip('"').rstrip("Z")
    if t[:1].isdigit() and len(t) > 2 and t[2] == " ":
        try:
            return _dt.datetime.strptime(t, "%d %b %Y %H:%M:%S.%f").isoformat()
        except ValueError:
            pass
    return t


def _table_columns(path, lineno, parts, epoch_text):
    """(state column indices, scale to SI, time column, whether the times are ISO strings) of a header."""
    header = [p.lower() for p in parts]
    for unit, cols in _STATE_COLUMNS.items():
        if all(c in header for c in cols):
            idx, scale = [header.index(c) for c in cols], 1.0 if unit == "m" else 1e3
            break
    else:
        raise ValueError(f"{path}:{lineno}: no state columns: give x_m, y_m, z_m, vx_m_s, vy_m_s, vz_m_s "
                         f"(or the same in km and km/s); the header has {parts}")
    if "t_s" in header and epoch_text is not None:
        return idx, scale, header.index("t_s"), False
    names = [c for c in TIME_COLUMNS if c in header]
    if not names:
        raise ValueError(f"{path}:{lineno}: no time column: give t_s with a header line "
                         "'t_s = seconds past <ISO time> UTC', or UTC times in a 'utc' column")
    return idx, scale, header.index(names[0]), True


def _table_row(path, lineno, line, parts, idx, scale, tcol, iso):
    """(time: seconds or ISO text, state [m, m/s]) of one data row; errors name the line."""
    try:
        vals = [float(parts[i]) * scale for i in idx]
    except (ValueError, IndexError):
        raise ValueError(f"{path}:{lineno}: non-numeric or missing field in {line.strip()!r}") from None
    if not np.all(np.isfinite(vals)):
        raise ValueError(f"{path}:{lineno}: non-finite value in {line.strip()!r}")
    if tcol >= len(parts):
        raise ValueError(f"{path}:{lineno}: no time field in {line.strip()!r}")
    if iso:
        return _utc_text(parts[tcol]), vals
    return number(parts[tcol], path, lineno, "the time"), vals


def _table_times(path, times, epoch_text):
    """(epoch, seconds past it) of the rows' times: seconds past the header's epoch, or ISO strings."""
    if epoch_text is not None:
        try:
            return Epoch(epoch_text, "UTC"), np.array(times, float)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{path}:1: the header's epoch {epoch_text!r} is not a UTC time: {exc}") from None
    try:
        epochs = Epoch(times, "UTC")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: a time is not an ISO UTC time ({exc}); the first is {times[0]!r}") from None
    return epochs[0], np.asarray(epochs - epochs[0], float)


def read_ephemeris_table(path) -> dict:
    """An ephemeris CSV, the toolkit's own or a foreign one (exported from Orekit, GMAT or a spreadsheet).

    Columns, by name (case-insensitive): the state in metres (``x_m`` ... ``vz_m_s``) or kilometres
    (``x_km`` ... ``vz_km_s``), GCRF/EME2000; the time as ``t_s`` with the header line's epoch
    ('t_s = seconds past ... UTC'), or as ISO UTC strings in a ``utc`` (``time_utc``, ``epoch``, ``date``,
    ``time``) column.  Returns ``{"epoch", "t", "states" [m, m/s], "name", "notes"}``; ``notes`` says
    what could not be checked (a file with no '# end: N rows' line may have lost rows at its end).
    Errors name the file and the line."""
    with open(path, errors="strict") as fh:
        try:
            lines = list(enumerate(fh, 1))
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    first = lines[0][1] if lines else ""
    ours = first.startswith("# ephemeris of")
    name = first[len("# ephemeris of "):].split(",")[0].strip() if ours else Path(path).stem
    epoch_text = first.split("seconds past ")[1].split(" UTC")[0] if "seconds past " in first else None
    columns = None
    times, x, at, dec = [], [], [], []
    end_rows = None
    for lineno, line in lines:
        count = end_row_count(line, f"{path}:{lineno}")
        if count is not None:
            end_rows = count
            continue
        if line.startswith("#") or not line.strip():
            continue
        parts = [p.strip().strip('"') for p in line.strip().split(",")]
        if columns is None:
            columns = _table_columns(path, lineno, parts, epoch_text)
            if columns[3]:
                epoch_text = None                  # the times are the rows' own
            continue
        t, vals = _table_row(path, lineno, line, parts, *columns)
        times.append(t)
        x.append(vals)
        at.append(lineno)
        dec.append(tuple(decimals(parts[i]) for i in columns[0]))
    if columns is None or not x:
        raise ValueError(f"{path}: no ephemeris rows")
    epoch, t = _table_times(path, times, epoch_text)
    notes = []
    if end_rows is None:
        notes.append(f"{path}: no '# end: N rows' line, so a truncated file cannot be told from a short one")
    elif end_rows != len(x):
        raise ValueError(f"{path}: {len(x)} rows, but its end line says {end_rows} (lines lost?)")
    _check_rows(path, at, t, dec)
    return {"epoch": epoch, "t": t, "states": np.array(x), "name": name, "notes": notes}


def read_ephemeris_csv(path):
    """(t_s, states) from a file written by :func:`write_ephemeris_csv` (or any file
    :func:`read_ephemeris_table` reads, t from its first row's time); errors name the line."""
    table = read_ephemeris_table(path)
    return table["t"], table["states"]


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
              comments=(), covariance=()):
    """CCSDS OEM 2.0 (KVN), GCRF, UTC, km and km/s.

    ``comments``: COMMENT lines, at the start of the metadata section (the only place after the header
    where the standard allows them).  ``covariance``: ``(t, P)`` pairs, P the (6, 6) GCRF state
    covariance [m, m/s] at time t, written as the covariance section (its lower triangle, km and km/s)."""
    utc = iso_many(epoch0, t, 3)
    out = ["CCSDS_OEM_VERS = 2.0", f"CREATION_DATE = {creation_date()}", f"ORIGINATOR = {originator}", "", "META_START"]
    out += [f"COMMENT {c}" for c in comments]
    out += [f"OBJECT_NAME = {name}", f"OBJECT_ID = {object_id or name}", "CENTER_NAME = EARTH",
            "REF_FRAME = GCRF", "TIME_SYSTEM = UTC", f"START_TIME = {utc[0]}", f"STOP_TIME = {utc[-1]}",
            "META_STOP", ""]
    for u, s in zip(utc, states):
        out.append(f"{u} " + " ".join(f"{x / 1e3:.9f}" for x in s[:3]) + " " + " ".join(f"{x / 1e3:.12f}" for x in s[3:6]))
    if len(covariance):
        out += ["", "COVARIANCE_START"]
        for tc, P in covariance:
            P = np.asarray(P, float) / 1e6                       # m^2, m^2/s, m^2/s^2 -> km^2, km^2/s, km^2/s^2
            if P.shape != (6, 6) or not np.all(np.isfinite(P)):
                raise ValueError(f"{path}: an OEM covariance must be a finite (6, 6) matrix (got shape {P.shape})")
            out += [f"EPOCH = {iso_many(epoch0, [tc], 3)[0]}", "COV_REF_FRAME = GCRF"]
            out += [" ".join(f"{P[i, j]:.7e}" for j in range(i + 1)) for i in range(6)]
        out.append("COVARIANCE_STOP")
    atomic_write_text(path, "\n".join(out) + "\n")


def epoch_covariance(sol, t) -> list:
    """``[(epoch, P)]`` for :func:`write_oem`: a solution's Cartesian state covariance at its epoch, when
    that epoch lies on the written grid ``t`` and the covariance is finite; else ``[]`` (no section)."""
    P = getattr(sol, "cartesian_covariance", None)
    t = np.asarray(t, float)
    if P is None or not len(t) or not np.all(np.isfinite(P)) or np.shape(P) != (6, 6):
        return []
    t0 = float(sol.epoch)
    return [(t0, np.asarray(P, float))] if t[0] - 1e-6 <= t0 <= t[-1] + 1e-6 else []


def read_oem(path):
    """(epochs (Epoch array, UTC), states [m, m/s], metadata) from a KVN OEM with UTC time system and
    GCRF frame; a covariance section is read into ``metadata["covariance"]`` as (epoch text, (6, 6)
    covariance [m, m/s]) pairs."""
    times, states, at, dec = [], [], [], []
    meta = {}
    in_meta = in_cov = False
    cov = []
    with open(path) as fh:
        for lineno, line in enumerate(fh, 1):
            s = line.strip()
            if not s or s.startswith("COMMENT"):
                continue
            if s in ("COVARIANCE_START", "COVARIANCE_STOP"):
                in_cov = s == "COVARIANCE_START"
                continue
            if in_cov:                                  # EPOCH, COV_REF_FRAME, then 6 rows of the lower triangle
                if s.startswith("EPOCH"):
                    cov.append([s.split("=", 1)[1].strip(), []])
                elif "=" not in s:
                    try:
                        row = [float(v) * 1e6 for v in s.split()]
                    except ValueError:
                        raise ValueError(f"{path}:{lineno}: non-numeric covariance row {s!r}") from None
                    k = len(cov[-1][1]) + 1 if cov else 1            # row k of the lower triangle has k numbers
                    if not cov or len(row) != k:
                        raise ValueError(f"{path}:{lineno}: covariance row {k} must have {k} numbers: {s!r}")
                    cov[-1][1].append(row)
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
    if cov:
        meta["covariance"] = []
        for when, low in cov:
            if len(low) != 6:
                raise ValueError(f"{path}: the covariance at {when} has {len(low)} rows, not 6")
            P = np.zeros((6, 6))
            for i, row in enumerate(low):
                P[i, :i + 1] = row
            meta["covariance"].append((when, P + np.tril(P, -1).T))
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
