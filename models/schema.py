"""A schema language for tables of settings (job files): each key's type and physical range, stated once.

A schema maps each table to its keys; each key is a :class:`Key` that states its type and its
physical range (finite, positive, bounded, one of a few words, a list of so many numbers).
:func:`check_tables` checks tables (read from TOML) against it: unknown tables and keys, wrong
types, values outside their range and missing required keys are :class:`JobError`\\ s that name
the key.  The layers above declare their tables with it (the tracking simulator's, the studies').

>>> schema = {"orbit": Table({"a_km": Key(NUMBER, required=True, above=6378.0, unit="km")})}
>>> check_tables({"orbit": {"a_km": 7000.0}}, schema, "job.toml")["orbit"]["a_km"]
7000.0
>>> try:
...     check_tables({"orbit": {"a_km": 70.0}}, schema, "job.toml")
... except JobError as exc:
...     print(exc)
job.toml: 'orbit.a_km' must be above 6378 km, got 70.0
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["JobError", "NUMBER", "Key", "Table", "check_table", "check_tables", "optional"]

NUMBER = (int, float)


class JobError(ValueError):
    """A job file problem; the message names the file, the key and what is wrong."""


def _type_name(t) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false", list: "a list",
             dict: "a table"}
    if isinstance(t, tuple):
        if set(t) == {int, float}:
            return "a number"
        return " or ".join(names.get(x, x.__name__) for x in t)
    return names.get(t, t.__name__)


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


@dataclass(frozen=True)
class Key:
    """One key of a job table: its type and its physical range, stated once.

    ``type``: a Python type or tuple of types (``NUMBER`` for int or float; a bool is never a number);
    numbers must be finite unless ``infinite`` (a sigma of inf means "no a-priori"); ``minimum`` /
    ``maximum`` are inclusive bounds, ``above`` / ``below`` exclusive ones; ``choices``: the allowed
    values; a list's ``items`` type (each item checked against the same bounds) and ``length``;
    ``table``: the schema of a sub-table; ``each``: the schema of every table of a list of tables;
    ``norm``: (least, largest) Euclidean length of a list of numbers (a position, a velocity), in
    ``unit``; ``unit``: named in the messages; ``hint``: added to a range refusal (the likely mistake)."""
    type: object
    required: bool = False
    minimum: float | None = None
    maximum: float | None = None
    above: float | None = None
    below: float | None = None
    choices: tuple | None = None
    items: object = None
    length: int | None = None
    min_length: int | None = None
    infinite: bool = False
    unique: bool = False
    norm: tuple | None = None
    table: dict | None = None
    each: dict | None = None
    unit: str = ""
    hint: str = ""
    doc: str = ""

    def _bounds_text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        parts = []
        if self.above is not None:
            parts.append(f"above {_fmt(self.above)}{u}")
        if self.minimum is not None:
            parts.append(f"at least {_fmt(self.minimum)}{u}")
        if self.below is not None:
            parts.append(f"below {_fmt(self.below)}{u}")
        if self.maximum is not None:
            parts.append(f"at most {_fmt(self.maximum)}{u}")
        return " and ".join(parts)

    def _number(self, v, where, path):
        if isinstance(v, float) and not math.isfinite(v) and not (self.infinite and v == math.inf):
            raise JobError(f"{path}: '{where}' must be a finite number, got {v!r}")
        bad = ((self.above is not None and not v > self.above) or (self.minimum is not None and not v >= self.minimum)
               or (self.below is not None and not v < self.below) or (self.maximum is not None and not v <= self.maximum))
        if bad:
            raise JobError(f"{path}: '{where}' must be {self._bounds_text()}, got {v!r}"
                           + (f" ({self.hint})" if self.hint else ""))

    def check(self, v, where, path):
        """Refuse ``v`` unless it has this key's type and range; returns it unchanged."""
        types = self.type if isinstance(self.type, tuple) else (self.type,)
        if (isinstance(v, bool) and bool not in types) or not isinstance(v, types):
            raise JobError(f"{path}: '{where}' must be {_type_name(self.type)}, got {type(v).__name__} {v!r}")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            self._number(v, where, path)
        if self.choices is not None and not isinstance(v, (list, dict)) and v not in self.choices:
            raise JobError(f"{path}: '{where}' must be one of {', '.join(map(str, self.choices))}, got {v!r}")
        if isinstance(v, list):
            self._list(v, where, path)
        if isinstance(v, dict) and self.table is not None:
            check_table(v, self.table, where, path)
        return v

    def _list(self, v, where, path):
        if self.length is not None and len(v) != self.length:
            raise JobError(f"{path}: '{where}' must list {self.length} values, got {len(v)}: {v!r}")
        if self.min_length is not None and len(v) < self.min_length:
            raise JobError(f"{path}: '{where}' must list at least {self.min_length} values, got {v!r}")
        if self.each is not None:
            for k, item in enumerate(v):
                if not isinstance(item, dict):
                    raise JobError(f"{path}: '{where}[{k}]' must be a table")
                check_table(item, self.each, f"{where}[{k}]", path)
        elif self.items is not None:
            item_key = Key(self.items, minimum=self.minimum, maximum=self.maximum, above=self.above,
                           below=self.below, choices=self.choices, infinite=self.infinite, unit=self.unit,
                           hint=self.hint)
            for k, item in enumerate(v):
                item_key.check(item, f"{where}[{k}]", path)
        if self.norm is not None and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            length = math.sqrt(sum(float(x) ** 2 for x in v))
            lo, hi = self.norm
            if not lo <= length <= hi:
                u = f" {self.unit}" if self.unit else ""
                raise JobError(f"{path}: '{where}' must have a length from {_fmt(float(lo))} to {_fmt(float(hi))}{u}, "
                               f"got {length:.6g}{u}" + (f" ({self.hint})" if self.hint else ""))
        if self.unique and len(set(map(repr, v))) != len(v):
            raise JobError(f"{path}: '{where}' lists a value twice: {v!r}")


@dataclass(frozen=True)
class Table:
    """The schema of one table of a job: its keys, and whether the job must have it.  ``keys`` None:
    the study checks the table itself (a table of named sub-tables); ``array``: a list of tables
    (``[[satellites]]``) each checked against ``keys``; ``named``: a table of named sub-tables
    (``[activity.high]``, ``[activity.low]``), each checked against ``keys``."""
    keys: dict | None = None
    required: bool = False
    array: bool = False
    min_items: int = 0
    named: bool = False


#: a job schema: table name -> Table
Tables = dict


def optional(keys: dict) -> dict:
    """The same keys, none of them required (a table that overrides parts of another)."""
    return {k: Key(**{**{f: getattr(v, f) for f in v.__dataclass_fields__}, "required": False}) for k, v in keys.items()}


def check_table(table: dict, schema: dict, where: str, path):
    """Check one table against ``schema`` (key -> :class:`Key`); returns the table."""
    for k, v in table.items():
        if k not in schema:
            raise JobError(f"{path}: unknown key '{where}.{k}'; allowed: {', '.join(schema)}")
        schema[k].check(v, f"{where}.{k}", path)
    for k, spec in schema.items():
        if spec.required and k not in table:
            raise JobError(f"{path}: missing required key '{where}.{k}'")
    return table


def check_tables(raw: dict, schema: Tables, path) -> dict:
    """Check every table of a job against its schema; returns ``raw``."""
    for name, value in raw.items():
        if name not in schema:
            raise JobError(f"{path}: unknown table '[{name}]'; allowed: {', '.join(schema)}")
        spec = schema[name]
        if spec.array:
            if not isinstance(value, list) or not all(isinstance(t, dict) for t in value):
                raise JobError(f"{path}: '{name}' must be one or more [[{name}]] tables")
            if spec.keys is not None:
                for k, t in enumerate(value):
                    check_table(t, spec.keys, f"{name}[{k}]", path)
        else:
            if not isinstance(value, dict):
                raise JobError(f"{path}: '{name}' must be a table ([{name}])")
            if spec.keys is not None and spec.named:
                for sub, t in value.items():
                    if not isinstance(t, dict):
                        raise JobError(f"{path}: '{name}.{sub}' must be a table ([{name}.{sub}])")
                    check_table(t, spec.keys, f"{name}.{sub}", path)
            elif spec.keys is not None:
                check_table(value, spec.keys, name, path)
    for name, spec in schema.items():
        if spec.required and name not in raw:
            raise JobError(f"{path}: missing table '[{name}]'" if not spec.array else
                           f"{path}: missing '[[{name}]]' (at least {max(spec.min_items, 1)})")
        if spec.array and name in raw and len(raw[name]) < spec.min_items:
            raise JobError(f"{path}: '[[{name}]]' needs at least {spec.min_items} tables, got {len(raw[name])}")
    return raw
