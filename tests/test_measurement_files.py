"""Property-based fuzzing of the measurement readers (CSV, Parquet, CCSDS TDM) and of the ephemeris
readers: a corrupted file raises the toolkit's own error naming the file (and the line, for text), or
reads back identical to the original -- never a silent change of a value, never another exception."""
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from measurements.container import Measurements, MeasurementError
from models.time import Epoch
from od.apps.study.ephemeris_files import read_ephemeris_csv, read_oem, write_ephemeris_csv, write_oem

EPOCH = Epoch("2004-09-29T00:00:00")


def _sample():
    rng = np.random.default_rng(5)
    n = 24
    t = np.repeat(np.arange(n // 2) * 30.0, 2)
    kind = np.tile(["gps_code", "gps_phase"], n // 2)
    other = np.array([f"G{1 + (i // 2) % 9:02d}" for i in range(n)], object)
    return Measurements(EPOCH, t, kind, rng.normal(2e7, 1e3, n), np.where(kind == "gps_code", 0.4, 0.007),
                        ["S"] * n, other, np.where(kind == "gps_phase", 3, -1), np.zeros(n, int))


ORIGINAL = _sample()
# what a corruption writes into a field: not a number, not finite, absurdly large, the wrong type or
# encoding.  (A plausible number in place of another cannot be told from the original by any reader of
# a format without checksums.)
JUNK = ["nan", "inf", "-inf", "1e999", "", "abc", "1.2.3", "é", "9" * 400, "gps_cod", "\x00", "1e300"]
OPS = ["truncate_file", "truncate_line", "duplicate_line", "swap_lines", "swap_columns", "replace_field",
       "drop_line", "latin1"]


def _corrupt_text(text, op, i, j, junk):
    lines = text.split("\n")
    data = [k for k, x in enumerate(lines) if x and not x.startswith("#")][1:]       # after the header
    k = data[i % len(data)]
    if op == "truncate_file":
        lines = lines[:k]
    elif op == "truncate_line":
        lines[k] = lines[k][: j % max(len(lines[k]), 1)]
    elif op == "duplicate_line":
        lines.insert(k, lines[k])
    elif op == "swap_lines":
        k2 = data[j % len(data)]
        lines[k], lines[k2] = lines[k2], lines[k]
    elif op == "swap_columns":
        # neighbours of different kinds; value <-> sigma (two plausible numbers) and arc <-> flag (two small
        # integers) would make a valid row with other values, which no reader can tell without a checksum
        parts = lines[k].split(",")
        a = (0, 1, 3, 4, 5)[j % 5]
        parts[a], parts[a + 1] = parts[a + 1], parts[a]
        lines[k] = ",".join(parts)
    elif op == "replace_field":
        # not the satellite name: a free-text name stays a valid name (the Problem refuses rows of a
        # satellite it does not estimate)
        parts = lines[k].split(",")
        parts[(0, 1, 2, 3, 5, 6, 7)[j % 7]] = junk
        lines[k] = ",".join(parts)
    elif op == "drop_line":
        del lines[k]
    return "\n".join(lines)


def _corrupt_data_line(lines, data, op, i, j, junk, sep=" ", fields=None, swap_with=None):
    """One corruption of the data line ``data[i]``: truncate, duplicate, drop, swap (with ``data[j]`` or
    ``swap_with(k)``), or replace one field (``fields`` restricts which) by ``junk``."""
    k = data[i % len(data)]
    if op == "truncate_line":
        lines[k] = lines[k][: j % max(len(lines[k]), 1)]
    elif op == "duplicate_line":
        lines.insert(k, lines[k])
    elif op == "drop_line":
        del lines[k]
    elif op == "swap_lines":
        k2 = swap_with(k) if swap_with is not None else data[j % len(data)]
        lines[k], lines[k2] = lines[k2], lines[k]
    else:
        parts = lines[k].split(sep) if sep != " " else lines[k].split()
        idx = fields if fields is not None else range(len(parts))
        parts[list(idx)[j % len(list(idx))]] = junk or "x"
        lines[k] = sep.join(parts)
    return lines


def _same_rows(a, b):
    """Same set of rows (order free), exactly."""
    if len(a) != len(b):
        return False
    key = lambda m: sorted(zip(m.t.tolist(), m.kind.tolist(), m.value.tolist(), m.sigma.tolist(), m.sat.tolist(),
                               m.other.tolist(), m.arc.tolist(), m.flag.tolist()))
    return key(a) == key(b)


def _subset_rows(a, b):
    rows = set(zip(b.t.tolist(), b.kind.tolist(), b.value.tolist(), b.sigma.tolist(), b.sat.tolist(),
                   b.other.tolist(), b.arc.tolist(), b.flag.tolist()))
    return all(r in rows for r in zip(a.t.tolist(), a.kind.tolist(), a.value.tolist(), a.sigma.tolist(),
                                      a.sat.tolist(), a.other.tolist(), a.arc.tolist(), a.flag.tolist()))


FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(op=st.sampled_from(OPS), i=st.integers(0, 10_000), j=st.integers(0, 10_000), junk=st.sampled_from(JUNK))
def test_fuzzed_csv(tmp_path, op, i, j, junk):
    src = tmp_path / "m.csv"
    ORIGINAL.to_csv(src)
    text = _corrupt_text(src.read_text(), op, i, j, junk)
    bad = tmp_path / "bad.csv"
    bad.write_bytes(text.encode("latin-1", "replace") if op == "latin1" else text.encode("utf-8"))
    try:
        back = Measurements.from_csv(bad)
    except MeasurementError as exc:
        assert "bad.csv" in str(exc)
        return
    if op in ("truncate_file", "drop_line"):
        assert _subset_rows(back, ORIGINAL)      # fewer rows, each one unchanged
    else:
        assert _same_rows(back, ORIGINAL), (op, i, j, junk)


@FUZZ
@given(col=st.sampled_from(["t", "value", "sigma", "arc"]), i=st.integers(0, 23),
       junk=st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -1.0, -5.0]))
def test_fuzzed_parquet(tmp_path, col, i, junk):
    assume(col != "arc" or np.isfinite(junk))          # an integer column holds no NaN
    m = _sample()
    getattr(m, col)[i] = junk
    p = tmp_path / "m.parquet"
    m.to_parquet(p)
    try:
        back = Measurements.from_parquet(p)
    except MeasurementError as exc:
        assert "m.parquet" in str(exc) and f"row {i}" in str(exc)
        return
    assert _same_rows(back, m)
    assert not (col == "sigma" and junk <= 0) and np.isfinite(junk)


@FUZZ
@given(op=st.sampled_from(["truncate_line", "duplicate_line", "replace_field", "swap_lines"]),
       i=st.integers(0, 10_000), j=st.integers(0, 10_000), junk=st.sampled_from(JUNK))
def test_fuzzed_tdm(tmp_path, op, i, j, junk):
    m = Measurements(EPOCH, np.arange(6) * 60.0, ["slr_range"] * 6, 7.0e6 + np.arange(6.0), np.full(6, 0.01),
                     ["S"] * 6, ["7090"] * 6)
    src = tmp_path / "m.tdm"
    m.to_tdm(src)
    lines = src.read_text().split("\n")
    data = [k for k, x in enumerate(lines) if x.startswith("RANGE =")]
    lines = _corrupt_data_line(lines, data, op, i, j, junk, fields=(2, 3))
    bad = tmp_path / "bad.tdm"
    bad.write_text("\n".join(lines))
    try:
        back = Measurements.from_tdm(bad, EPOCH, sigma=0.01)
    except MeasurementError as exc:
        assert "bad.tdm" in str(exc)
        return
    assert _same_rows(back, m) or (op == "truncate_line" and _subset_rows(back, m))


@FUZZ
@given(op=st.sampled_from(["truncate_line", "duplicate_line", "swap_lines", "replace_field", "drop_line"]),
       i=st.integers(0, 10_000), j=st.integers(0, 10_000), junk=st.sampled_from(JUNK),
       fmt=st.sampled_from(["csv", "oem"]))
def test_fuzzed_ephemeris_files(tmp_path, op, i, j, junk, fmt):
    t = np.arange(12) * 60.0
    x = np.column_stack([7e6 + t, t, t, 7.5e3 + 0 * t, 0 * t, 0 * t])
    src = tmp_path / f"e.{fmt}"
    (write_ephemeris_csv if fmt == "csv" else write_oem)(src, EPOCH, t, x, "S")
    lines = src.read_text().split("\n")
    if fmt == "csv":
        data = [k for k, s in enumerate(lines) if s[:1].isdigit()]
        sep = ","
    else:
        data = [k for k, s in enumerate(lines) if s[:4].isdigit()]
        sep = " "
    lines = _corrupt_data_line(lines, data, op, i, j, junk, sep=sep)
    bad = tmp_path / f"bad.{fmt}"
    bad.write_text("\n".join(lines))
    try:
        if fmt == "csv":
            tb, xb = read_ephemeris_csv(bad)
        else:
            ep, xb, _ = read_oem(bad)
            tb = np.array([e - EPOCH for e in ep]) if not np.isscalar(ep) else ep
    except ValueError as exc:                       # the toolkit's readers raise ValueError subclasses naming the file
        assert f"bad.{fmt}" in str(exc)
        return
    tb = np.asarray(tb, float)
    rows = {tuple(np.round(np.concatenate([[a], b]), 6)) for a, b in zip(t, x)}
    got = {tuple(np.round(np.concatenate([[a], b]), 6)) for a, b in zip(tb, xb)}
    # an OEM carries no row count: a whole data line dropped leaves a valid, shorter ephemeris
    assert got <= rows, (op, i, j, junk)
    if fmt == "csv" or op not in ("drop_line", "truncate_line"):
        assert got == rows, (op, i, j, junk)


@pytest.fixture(scope="module")
def sp3_case(tmp_path_factory):
    from measurements.gps import almanac_constellation, read_sp3, write_sp3
    from models.frames import ConstantRateRotation
    rot = ConstantRateRotation(EPOCH, 0.0)
    gps = almanac_constellation(rot)
    d = tmp_path_factory.mktemp("sp3")
    write_sp3(d / "g.sp3", gps, np.arange(6) * 900.0, EPOCH)
    return rot, (d / "g.sp3").read_text(), read_sp3(d / "g.sp3", rot)


@FUZZ
@given(op=st.sampled_from(["truncate_line", "duplicate_line", "drop_line", "swap_lines", "replace_field"]),
       i=st.integers(0, 10_000), j=st.integers(0, 10_000), junk=st.sampled_from(JUNK))
def test_fuzzed_sp3(tmp_path, sp3_case, op, i, j, junk):
    from measurements.gps import read_sp3
    rot, text, ref = sp3_case
    lines = text.split("\n")
    data = [k for k, s in enumerate(lines) if s.startswith(("PG", "*"))]
    epochs = [e for e in data if lines[e].startswith("*")]

    def same_block(k):
        """Within one epoch block (a reordering), or another epoch line: one satellite's records swapped
        between two epochs would be a valid file with other values."""
        if lines[k].startswith("*"):
            return epochs[j % len(epochs)]
        head = max(e for e in epochs if e <= k)
        block = [q for q in data if max(e for e in epochs if e <= q) == head]
        return block[j % len(block)]
    lines = _corrupt_data_line(lines, data, op, i, j, junk, swap_with=same_block)
    bad = tmp_path / "bad.sp3"
    bad.write_text("\n".join(lines))
    try:
        back = read_sp3(bad, rot)
    except ValueError as exc:
        assert "bad.sp3" in str(exc)
        return
    # swapping two satellites' lines within an epoch only reorders them: the same content
    assert back.prns == ref.prns and np.array_equal(back.ts, ref.ts)
    assert np.array_equal(back.P, ref.P), (op, i, j, junk)


def test_fuzzed_tle_lines():
    """Corruptions of a TLE (truncation, a character replaced by junk or by another digit, a line
    duplicated or swapped, a character deleted) raise TLEError naming the line, or give the same TLE.
    (A digit pair swapped or a '-' turned into '1' keeps the modulo-10 checksum: no reader can tell.)"""
    from hypothesis import given as _given
    from models.tle import TLE, TLEError
    l1 = "1 25544U 98067A   04273.50000000  .00016717  00000-0  10270-3 0  9008"
    l2 = "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391 12345"
    ref = TLE.from_lines(l1, l2)

    @FUZZ
    @_given(op=st.sampled_from(["truncate", "replace", "digit", "delete", "duplicate", "swap"]),
            which=st.integers(0, 1), k=st.integers(0, 68), junk=st.sampled_from(list("xX.+ #é") + ["nan"]),
            d=st.integers(1, 9))
    @example(op="replace", which=0, k=34, junk="+", d=1)      # ' +00016717': a number, not an ndot/2 field
    @example(op="replace", which=0, k=66, junk=" ", d=1)      # "90 8": a blank between the digits of an integer field
    def run(op, which, k, junk, d):
        lines = [l1, l2]
        ln = lines[which]
        if op == "truncate":
            ln = ln[:k]
        elif op == "replace":
            if which == 0 and 9 <= k < 17 and ln[k].isalpha() and (junk.isalpha() or junk == " "):
                return                        # another launch piece letter: a valid designator
            if which == 0 and 14 <= k < 17 and ln[k] == " " and junk.isalpha():
                return                        # a longer launch piece (columns 15-17): a valid designator
            ln = ln[:k] + junk + ln[k + 1:]
        elif op == "digit":
            if not ln[k].isdigit():
                return
            ln = ln[:k] + str((int(ln[k]) + d) % 10) + ln[k + 1:]
        elif op == "delete":
            ln = ln[:k] + ln[k + 1:]
        lines[which] = ln
        if op == "duplicate":
            lines = [lines[which], lines[which]]
        elif op == "swap":
            lines = lines[::-1]
        try:
            t = TLE.from_lines(*lines)
        except TLEError as exc:
            assert "line" in str(exc)
            return
        assert t.lines() == ref.lines(), (op, which, k, junk, d)
    run()
