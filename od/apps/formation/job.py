"""The formation job: the [formation] table of ``od formation``, its defaults in one place -- the shipped
default job ``data/jobs/grace_formation.toml`` -- and the checks at load.

A job file states what it changes; every key it leaves out keeps the default job's value, and a
drift cycle's missing keys take those of the default job's first cycle.

>>> job = load_formation_job()
>>> [c["db_model"] for c in job.cycles], job.cycle_days
(['constant', 'pitch2'], 240.0)
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

from models.files import DATA_DIR

from ..study.schema import NUMBER, JobBase, JobError, Key, Table, check_tables, read_toml

__all__ = ["DEFAULT_FORMATION", "SCHEMA", "FormationJob", "load_formation_job", "DB_MODELS"]

DEFAULT_FORMATION = DATA_DIR / "jobs" / "grace_formation.toml"
DB_MODELS = ("constant", "pitch2")
CYCLE_KEYS = {"label": Key(str), "density_scale": Key(NUMBER, above=0.0, maximum=100.0),
              "db_model": Key(str, choices=DB_MODELS),
              "days": Key(NUMBER, above=0.0, maximum=2000.0, unit="days"),    # this case's length
              # true: the initial Da is iterated until the cycle fills the 90 km box (DL imposed);
              # false: the initial Da of eq. (5), and DL and t_cyc are outputs
              "fill_box": Key(bool)}
SCHEMA = {"formation": Table({"cycle_days": Key(NUMBER, minimum=0.0, maximum=2000.0, unit="days"),
                              "output_dir": Key(str), "cycle": Key(list, each=CYCLE_KEYS),
                              "isp": Key(NUMBER, above=0.0, maximum=500.0, unit="s"),
                              # the one-cycle shorthand (and the command line's --density-scale, --db-model)
                              "density_scale": CYCLE_KEYS["density_scale"], "db_model": CYCLE_KEYS["db_model"]},
                             required=True)}


@dataclass
class FormationJob(JobBase):
    cycle_days: float = 240.0
    cycles: list = field(default_factory=list)
    isp: float = 70.0


def _cycle(c, first, days):
    """A drift-cycle case with the default first cycle's values for the keys it leaves out, ``days``
    if it sets none, and a label."""
    case = {**{k: v for k, v in first.items() if k != "label"}, **c}
    if days is not None:
        case.setdefault("days", float(days))
    case.setdefault("label", f"density x{float(case['density_scale']):g}, "
                             f"{'constant' if case['db_model'] == 'constant' else 'pitch-following'} DB")
    return case


def load_formation_job(path=None, overrides=None) -> FormationJob:
    """Read and check a formation job (None: the default job); keys it leaves out keep the default's."""
    default = read_toml(DEFAULT_FORMATION)
    check_tables(default, SCHEMA, DEFAULT_FORMATION)
    p = Path(path) if path is not None else DEFAULT_FORMATION
    raw = read_toml(p) if path is not None else copy.deepcopy(default)
    table = raw.setdefault("formation", {}) if isinstance(raw.get("formation", {}), dict) else raw["formation"]
    for key, value in (overrides or {}).items():
        table[key.split(".", 1)[1]] = value
    check_tables(raw, SCHEMA, p)
    f = raw["formation"]
    shorthand = {k: f.pop(k) for k in ("density_scale", "db_model") if k in f}
    first = default["formation"]["cycle"][0]
    if shorthand:
        from_cli = any(k.split(".", 1)[1] in shorthand for k in (overrides or {}))
        if "cycle" in f and not from_cli:
            raise JobError(f"{p}: give either [[formation.cycle]] tables or formation.density_scale/db_model, "
                           "not both")
        base = f.get("cycle", default["formation"]["cycle"])[0] if from_cli else {}
        f["cycle"] = [{**{k: v for k, v in base.items() if k != "label"}, **shorthand}]
    merged = {**default["formation"], **f}
    days = float(merged["cycle_days"])
    cycles = [_cycle(c, first, days if days > 0 else None) for c in merged["cycle"]]
    raw = {"formation": {**merged, "cycle": cycles}}
    return FormationJob(p, raw, "grace-formation", Path(merged.get("output_dir", "runs")), days, cycles,
                        float(merged.get("isp", 70.0)))
