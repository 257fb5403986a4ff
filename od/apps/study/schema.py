"""Job files: one loader over the schema language of :mod:`models.schema`, every refusal naming the key.

:func:`load_tables` reads a TOML job (a UTF-8 byte-order mark is accepted), lays the command line's
overrides over it, and checks every table against the study's schema.  A study then reads its typed
job from the checked tables and adds the checks that need several keys at once.

>>> schema = {"scenario": Table({"seed": Key(int, minimum=0)})}
>>> apply_overrides({}, {"scenario.seed": 3}, schema)
{'scenario': {'seed': 3}}
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:                                   # pragma: no cover
    import tomli as tomllib

from models.files import UnsafeName, safe_filename
from models.schema import NUMBER, JobError, Key, Table, Tables, check_table, check_tables, optional

__all__ = ["JobError", "NUMBER", "Key", "Table", "check_table", "check_tables", "optional", "load_tables", "read_toml",
           "checked_name", "number_list", "apply_overrides", "JobBase", "job_epoch", "EPOCH_YEARS"]

def read_toml(p: Path) -> dict:
    """A job file's tables; a missing file, a folder, a non-UTF-8 file or a TOML syntax error is a JobError
    naming the file.  A UTF-8 byte-order mark (written by some editors) is accepted."""
    p = Path(p)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise JobError(f"job file not found: {p}") from None
    except IsADirectoryError:
        raise JobError(f"{p}: is a folder, not a job file") from None
    except UnicodeDecodeError as exc:
        raise JobError(f"{p}: not a UTF-8 text (TOML) file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise JobError(f"{p}: cannot be read ({exc.strerror})") from None
    try:
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise JobError(f"{p}: not valid TOML: {exc}") from None


def apply_overrides(raw: dict, overrides: dict | None, schema: Tables) -> dict:
    """Lay ``overrides`` {"table.key": value} (the command line's options) over the job's tables."""
    for key, value in (overrides or {}).items():
        table, _, name = key.partition(".")
        if not name or table not in schema or schema[table].array or schema[table].keys is None:
            raise JobError(f"override {key!r}: expected 'table.key' with table one of "
                           f"{', '.join(k for k, v in schema.items() if v.keys is not None and not v.array)}")
        raw.setdefault(table, {})[name] = value
    return raw


def load_tables(path, schema: Tables, overrides: dict | None = None) -> dict:
    """Read the job file ``path``, apply ``overrides`` and check it against ``schema``: the checked tables."""
    p = Path(path)
    raw = apply_overrides(read_toml(p), overrides, schema)
    return check_tables(raw, schema, p)


#: the years a job's date may name: UTC (and its leap-second table) begins in 1960; past 2100 the
#: toolkit's time scales have no basis
EPOCH_YEARS = (1960, 2100)


def job_epoch(value, key, path, scale: str = "UTC"):
    """A job's date (ISO text) as an Epoch in ``scale``; not a date, or a year outside
    :data:`EPOCH_YEARS`, is a JobError naming the key."""
    from models.time import Epoch
    text = str(value).strip()
    year = text[:4]
    if not (year.isdigit() and EPOCH_YEARS[0] <= int(year) <= EPOCH_YEARS[1]):
        raise JobError(f"{path}: '{key}' must be a date (ISO, e.g. 2004-09-29T00:00:00) of the years "
                       f"{EPOCH_YEARS[0]} to {EPOCH_YEARS[1]}, got {value!r}")
    try:
        return Epoch(text, scale)
    except Exception as exc:                                   # noqa: BLE001 - named below
        raise JobError(f"{path}: '{key}' is not an ISO date ({exc})") from None


def checked_name(value, key, path) -> str:
    """A name from a job that becomes part of a file name: refused, with the key, if it is not safe."""
    try:
        return safe_filename(value, key)
    except UnsafeName as exc:
        raise JobError(f"{path}: {exc}") from None


def number_list(v, n, where, path):
    """A job's list of ``n`` finite numbers as an array; otherwise a JobError naming the key."""
    Key(list, items=NUMBER, length=n).check(v, where, path)
    return np.array(v, float)


@dataclass
class JobBase:
    """What every study's job has: where it came from, its checked tables (the settings digests cover
    them), its name (the study folder's name) and the base folder of the study folders."""
    path: Path
    raw: dict
    name: str
    output_dir: Path = field(default_factory=lambda: Path("runs"))
