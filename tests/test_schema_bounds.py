"""Every key of every command's job, given a value outside what its schema states (its type, its
range, its choices, its length, the length of its vector, a repeated item): refused by the
command's loader with one line naming the key.

The values are derived from the schema itself (:class:`models.schema.Key`), not listed by hand, so a
key added to a schema is covered, and a bound stated there is one the loader enforces.  The jobs are
the shipped ones; a key absent from a shipped job is put into it with the bad value."""
from __future__ import annotations

import copy
import math
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.files import DATA_DIR
from models.schema import JobError, Key

JOBS = DATA_DIR / "jobs"


def _commands():
    from od.apps.calibration import campaign, job as calibrate
    from od.apps.dragfree import job as dragfree
    from od.apps.fit import job as fit
    from od.apps.fit.gps import job as gps
    from od.apps.formation import job as formation
    from od.apps.grm import job as grm
    from od.apps.simulate import job as simulate
    return {
        "fit": (fit.load_fit_job, JOBS / "lageos2_fit.toml", fit.SCHEMA),
        "fit-gps": (gps.load_gps_fit_job, JOBS / "grace_b_gps_fit.toml", gps.SCHEMA),
        "simulate": (simulate.load_simulate_job, JOBS / "default_simulate.toml", simulate.SCHEMA),
        "calibrate": (calibrate.load_calibration_job, JOBS / "default_calibrate.toml", calibrate.SCHEMA),
        "campaign": (campaign.load_campaign, JOBS / "campaign_table1.toml", campaign.SCHEMA),
        "dragfree": (dragfree.load_dragfree_job, JOBS / "dragfree.toml", dragfree.SCHEMA),
        "formation": (formation.load_formation_job, JOBS / "grace_formation.toml", formation.SCHEMA),
        "grm": (grm.load_grm_job, JOBS / "grm_study.toml", grm.SCHEMA),
    }


COMMANDS = _commands()


def _types(key: Key):
    return key.type if isinstance(key.type, tuple) else (key.type,)


def _is_number_key(key: Key) -> bool:
    t = _types(key)
    return (int in t or float in t) and dict not in t


def bad_values(key: Key, current=None) -> list:
    """Values the schema of ``key`` refuses, each with the reason: derived from the key's statement."""
    t = _types(key)
    out = []
    # the wrong type
    if str not in t:
        out.append(("a string", "text"))
    elif list not in t and dict not in t:
        out.append(("a number", 5))
    if bool not in t and (str in t or list in t or int in t or float in t):
        out.append(("a boolean", True))
    if int in t and float not in t:
        out.append(("a fraction for an integer", 1.5))
    if bool in t:
        out.append(("a word for true or false", "yes"))
    # the range of a number (of the key, or of each item of its list)
    number = _is_number_key(key) or (list in t and key.items is not None and
                                     set(key.items if isinstance(key.items, tuple) else (key.items,)) & {int, float})
    if number:
        wrap = (lambda v: [v] * (key.length or 1)) if list in t and not _is_number_key(key) else (lambda v: v)
        floats = float in t or (key.items is not None and float in (key.items if isinstance(key.items, tuple)
                                                                      else (key.items,)))
        if floats:
            out.append(("not a number", wrap(math.nan)))
            if not key.infinite:
                out.append(("infinite", wrap(math.inf)))
        if key.minimum is not None:
            out.append(("below the minimum", wrap(key.minimum - (abs(key.minimum) * 0.5 + 1))))
        if key.above is not None:
            out.append(("at the exclusive lower bound", wrap(key.above)))
        if key.maximum is not None:
            out.append(("above the maximum", wrap(key.maximum + abs(key.maximum) + 1)))
        if key.below is not None:
            out.append(("at the exclusive upper bound", wrap(key.below)))
    if key.choices is not None:
        bad = "no-such-choice" if str in t or (key.items is str) else -12345
        out.append(("not one of the choices", [bad] if list in t else bad))
    if list in t and isinstance(current, list) and current:
        if key.length is not None:
            out.append(("one item too many", current + current[-1:]))
        if key.min_length is not None and key.min_length > 0:
            out.append(("too few items", current[:key.min_length - 1]))
        if key.unique:
            out.append(("an item twice", current + current[:1]))
        length = math.sqrt(sum(float(x) ** 2 for x in current)) if all(isinstance(x, (int, float)) for x in current) \
            else 0.0
        if key.norm is not None and length > 0:
            lo, hi = key.norm
            out.append(("a vector far too short", [x * (lo * 1e-3 / length) for x in current]))
            out.append(("a vector far too long", [x * (hi * 1e3 / length) for x in current]))
    return out


def _walk(schema_keys: dict, node, path, where, out):
    """(path into the job's tables, the key's name in messages, Key, current value) for every key."""
    for name, key in schema_keys.items():
        here, w = path + [name], f"{where}.{name}"
        current = node.get(name) if isinstance(node, dict) else None
        out.append((here, w, key, current))
        if key.table is not None and isinstance(current, dict):
            _walk(key.table, current, here, w, out)
        if key.each is not None and isinstance(current, list) and current and isinstance(current[0], dict):
            _walk(key.each, current[0], here + [0], f"{w}[0]", out)


def key_cases(command):
    """Every (path, where, Key, current) of a command's schema, over its shipped job."""
    _, job, schema = COMMANDS[command]
    raw = tomllib.loads(job.read_text())
    out = []
    for table, spec in schema.items():
        assert spec.keys is not None, f"{command}: table [{table}] states no keys"
        if spec.named:
            for sub, t in (raw.get(table) or {}).items():
                _walk(spec.keys, t, [table, sub], f"{table}.{sub}", out)
        elif spec.array:
            items = raw.get(table) or [{}]
            _walk(spec.keys, items[0], [table, 0], f"{table}[0]", out)
        else:
            _walk(spec.keys, raw.get(table, {}), [table], table, out)
    return raw, out


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(raw: dict) -> str:
    """Tables as TOML, each top-level table on one line as an inline table."""
    return "\n".join(f'"{k}" = {toml_value(v)}' for k, v in raw.items()) + "\n"


def _set(raw, path, value):
    """Put ``value`` at ``path`` (table names and list indices), making the tables on the way."""
    node = raw
    for p, nxt in zip(path[:-1], path[1:]):
        if isinstance(p, int):
            while len(node) <= p:
                node.append({})
            node = node[p]
        else:
            node = node.setdefault(p, [] if isinstance(nxt, int) else {})
    node[path[-1]] = value


def _absolute_paths(raw, job):
    """The job's relative file names, made absolute (the job is written elsewhere)."""
    def fix(v):
        if isinstance(v, str) and ("/" in v or v.endswith((".toml", ".snx", ".sgf", ".npt"))) and \
                (job.parent / v).exists():
            return str((job.parent / v).resolve())
        if isinstance(v, str) and (DATA_DIR.parent / v).exists() and "/" in v:
            return str((DATA_DIR.parent / v).resolve())
        if isinstance(v, list):
            return [fix(x) for x in v]
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        return v
    return fix(raw)


def test_every_command_has_keys_to_check():
    counts = {c: len(key_cases(c)[1]) for c in COMMANDS}
    assert all(n >= 3 for n in counts.values()), counts
    assert sum(counts.values()) > 300, counts


def test_the_shipped_jobs_load(tmp_path):
    """The baseline: each shipped job, written back through the test's TOML writer, loads."""
    for command, (load, job, _) in COMMANDS.items():
        raw = _absolute_paths(tomllib.loads(job.read_text()), job)
        p = tmp_path / f"{command}.toml"
        p.write_text(toml_text(raw))
        load(p)


def _refusal(command, raw, path, where, value, tmp_path):
    """None if the loader refuses the job with ``value`` at ``path`` in one line naming ``where``;
    otherwise what it did."""
    load, job, _ = COMMANDS[command]
    bad = _absolute_paths(copy.deepcopy(raw), job)
    _set(bad, path, value)
    p = tmp_path / "job.toml"
    p.write_text(toml_text(bad))
    try:
        load(p)
    except JobError as exc:
        msg = str(exc)
        if "\n" in msg or where not in msg:
            return f"refused, but the message does not name it on one line: {msg}"
        return None
    except Exception as exc:                                       # noqa: BLE001 - the finding
        return f"{type(exc).__name__}: {exc}"
    return "accepted"


def test_every_value_outside_the_schema_is_refused_naming_the_key(tmp_path):
    """Every key of every command, with each value its schema refuses."""
    failures, tried = [], 0
    for command in COMMANDS:
        raw, keys = key_cases(command)
        for path, where, key, current in keys:
            values = bad_values(key, current)
            if not values:
                failures.append(f"{command} {where}: no value outside its schema could be derived")
            for why, value in values:
                tried += 1
                got = _refusal(command, raw, path, where, value, tmp_path)
                if got is not None:
                    failures.append(f"{command} {where} = {value!r} ({why}): {got}")
    assert tried > 1500
    assert not failures, f"{len(failures)} of {tried}:\n" + "\n".join(failures[:40])


NUMBER_KEYS = [(c, i) for c in COMMANDS for i, (_, _, k, _) in enumerate(key_cases(c)[1])
               if _is_number_key(k) and any(b is not None for b in (k.minimum, k.maximum, k.above, k.below))]


@st.composite
def outside(draw, key: Key):
    """A finite number outside the key's range, drawn anywhere beyond one of its bounds."""
    sides = []
    lo = key.minimum if key.minimum is not None else key.above
    hi = key.maximum if key.maximum is not None else key.below
    if lo is not None:
        sides.append(st.floats(max_value=lo, exclude_max=key.above is None, allow_nan=False, allow_infinity=False,
                               min_value=-1e300))
    if hi is not None:
        sides.append(st.floats(min_value=hi, exclude_min=key.below is None, allow_nan=False, allow_infinity=False,
                               max_value=1e300))
    v = draw(st.one_of(sides))
    if int in _types(key) and float not in _types(key):
        v = int(math.floor(v) if lo is not None and v <= lo else math.ceil(v))
        if lo is not None and key.above is not None and v > lo and (hi is None or v < hi):
            v = int(lo)
    return v


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data(), case=st.sampled_from(NUMBER_KEYS))
def test_any_number_beyond_a_bound_is_refused(tmp_path, data, case):
    """Hypothesis draws the number: anywhere beyond the key's bounds, not only just past them."""
    command, index = case
    raw, keys = key_cases(command)
    path, where, key, _ = keys[index]
    value = data.draw(outside(key))
    try:
        key.check(value, where, "x")
    except JobError:
        pass
    else:                                   # an integer rounded back inside: nothing to test
        return
    got = _refusal(command, raw, path, where, value, tmp_path)
    assert got is None, f"{command} {where} = {value!r}: {got}"


def test_every_number_states_its_range():
    """A number (or a list of numbers) with no bound, no choices and no length bound in its schema
    would take any value: every one states where it stops."""
    loose = []
    for command in COMMANDS:
        for _, where, key, _ in key_cases(command)[1]:
            t = _types(key)
            items = key.items if isinstance(key.items, tuple) else (key.items,)
            numeric = _is_number_key(key) or (list in t and bool(set(items) & {int, float}))
            if numeric and key.choices is None and key.norm is None and \
                    all(b is None for b in (key.minimum, key.maximum, key.above, key.below)):
                loose.append(f"{command} {where}")
    assert not loose, loose


def test_every_tle_fit_option_outside_its_schema_is_refused_naming_it():
    """od tle fit takes its settings from the command line: each one, with each value its schema
    refuses, is refused naming the key (the command line adds the option's flag)."""
    from od.apps import tle
    base = {"fit.ephemeris": str(JOBS / "default_simulate.toml")}
    failures, tried = [], 0
    for name, key in tle.SCHEMA["fit"].keys.items():
        for why, value in bad_values(key, None):
            tried += 1
            try:
                tle.load_tle_job(None, {**base, f"fit.{name}": value})
            except JobError as exc:
                if f"fit.{name}" not in str(exc):
                    failures.append(f"{name} = {value!r} ({why}): {exc}")
            except Exception as exc:                               # noqa: BLE001 - the finding
                failures.append(f"{name} = {value!r} ({why}): {type(exc).__name__}: {exc}")
            else:
                failures.append(f"{name} = {value!r} ({why}): accepted")
    assert tried > 20 and not failures, failures
