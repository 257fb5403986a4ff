"""GNSS file readers: RINEX 2.x/3.x observations (plain and compact), ANTEX, SP3 with clocks; each
refusal names the file and line."""
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from measurements.antex import AntexError, read_antex
from measurements.gps import read_sp3
from measurements.rinex import RinexError, read_rinex_obs
from models.files import DATA_DIR
from models.frames import IAU2006Rotation
from models.time import Epoch

GRACE = DATA_DIR / "gps" / "grace-b-2010"
DAY = Epoch("2010-07-27T00:00:00", "GPS")

HEADER2 = """\
     2.11           OBSERVATION DATA    G (GPS)             RINEX VERSION / TYPE
test                                                        PGM / RUN BY / DATE
     4    L1    L2    P1    P2                              # / TYPES OF OBSERV
    10.000                                                  INTERVAL
  2010     7    27     0     0    0.0000000     GPS         TIME OF FIRST OBS
                                                            END OF HEADER
"""


def _field(v, lli=" ", ssi=" "):
    return " " * 16 if v is None else f"{v:14.3f}{lli}{ssi}"


def _epoch2(sec, sats, flag=0):
    head = f" 10  7 27  0  0{sec:11.7f}  {flag}{len(sats):3d}"
    lines = []
    for k in range(0, len(sats), 12):
        part = "".join(sats[k:k + 12])
        lines.append((head if k == 0 else " " * 32) + part)
    return lines


def rinex2(epochs):
    """A RINEX 2.11 file from [(seconds, {sat: [L1, L2, P1, P2]})]."""
    out = HEADER2.splitlines()
    for sec, obs in epochs:
        out += _epoch2(sec, list(obs))
        for vals in obs.values():
            out.append("".join(_field(v) for v in vals))
    return "\n".join(out) + "\n"


def _obs(k, n=3):
    return {f"G{j + 1:02d}": [1.1e8 + k + j, 8.6e7 + k, 2.1e7 + 10 * j + k, 2.1e7 + 10 * j + k + 3.0] for j in range(n)}


def test_rinex2_values_indicators_and_many_satellites(tmp_path):
    text = rinex2([(0.0, _obs(0, 14)), (10.0, _obs(1, 3))])
    # a loss-of-lock indicator and a signal strength on the first L1 of the second epoch
    lines = text.splitlines()
    k = next(i for i, l in enumerate(lines) if l.startswith(" 10  7 27  0  0 10.")) + 1
    lines[k] = lines[k][:14] + "17" + lines[k][16:]
    f = tmp_path / "a.10o"
    f.write_text("\r\n".join(lines) + "\r\n")            # Windows line endings are accepted
    o = read_rinex_obs(f)
    assert o.types == ["L1", "L2", "P1", "P2"] and o.t.tolist() == [0.0, 10.0]
    assert len(o.sats) == 14 and o.sats[-1] == "G14"      # 14 satellites: a continuation line
    assert o.obs["P2"][0, o.index("G14")] == pytest.approx(2.1e7 + 130 + 3.0, abs=1e-3)
    assert math.isnan(o.obs["L1"][1, o.index("G05")])
    assert o.lli["L1"][1, 0] == 1 and o.ssi["L1"][1, 0] == 7
    assert o.epoch.iso("GPS", 0).startswith("2010-07-27T00:00:00")


def test_rinex2_event_flags(tmp_path):
    body = rinex2([(0.0, _obs(0))]).splitlines()
    event = [" 10  7 27  0  0  5.0000000  4  2", "event comment one                                           COMMENT",
             "event comment two                                           COMMENT"]
    slip = _epoch2(10.0, ["G02"], flag=6) + ["".join(_field(v) for v in _obs(1)["G02"])]
    after = rinex2([(10.0, _obs(1))]).splitlines()[len(HEADER2.splitlines()):]
    f = tmp_path / "b.10o"
    f.write_text("\n".join(body + event + slip + after) + "\n")
    o = read_rinex_obs(f)
    assert o.t.tolist() == [0.0, 10.0]
    assert [e[2] for e in o.events] == [4, 6]
    assert o.lli["L1"][1, o.index("G02")] & 1 and not o.lli["L1"][1, o.index("G01")] & 1
    assert not o.lli["P1"][1, o.index("G02")]


def test_rinex3(tmp_path):
    head = """\
     3.04           OBSERVATION DATA    M                   RINEX VERSION / TYPE
G    4 C1C L1C C2W L2W                                      SYS / # / OBS TYPES
E    2 C1C L1C                                              SYS / # / OBS TYPES
                                                            END OF HEADER
"""
    rec = [
        "> 2010 07 27 00 00  0.0000000  0  2",
        "G05" + _field(21000000.123) + _field(110000000.456, " ", "8") + _field(21000003.0) + _field(86000000.0),
        "E11" + _field(23000000.5) + _field(120000000.25),
        "> 2010 07 27 00 00 10.0000000  0  1",
        "G05" + _field(21000010.123) + _field(110000050.456) + _field(21000013.0) + _field(86000040.0)]
    f = tmp_path / "c.rnx"
    f.write_text(head + "\n".join(rec) + "\n")
    o = read_rinex_obs(f)
    assert o.sats == ["E11", "G05"] and o.t.tolist() == [0.0, 10.0]
    assert o.obs["C1C"][0, o.index("E11")] == pytest.approx(23000000.5)
    assert o.obs["L2W"][1, o.index("G05")] == pytest.approx(86000040.0)
    assert math.isnan(o.obs["C2W"][0, o.index("E11")]) and o.ssi["L1C"][0, o.index("G05")] == 8
    rec[4] = rec[4].replace("G05", "Q05")
    f.write_text(head + "\n".join(rec) + "\n")
    with pytest.raises(RinexError, match=rf"{f}:9: expected a satellite record"):
        read_rinex_obs(f)


@pytest.mark.parametrize("change, message", [
    (lambda ls: ls[:-1], "ends inside the epoch"),
    (lambda ls: [l.replace("  0  3G01", "  0  4G01") if "G01G02G03" in l else l for l in ls], "announces 4 satellites"),
    (lambda ls: [l.replace("    L1    L2    P1    P2", "    L1    L2    P1    Q9") for l in ls], "unknown observation type 'Q9'"),
    (lambda ls: [l.replace("110000001.000", "11000x001.000") for l in ls], "is not an F14.3 number"),
    (lambda ls: [l.replace(" 10  7 27  0  0 10.0000000", " 10 13 27  0  0 10.0000000") for l in ls], "impossible epoch"),
])
def test_rinex_refusals_name_the_line(tmp_path, change, message):
    lines = rinex2([(0.0, _obs(0)), (10.0, _obs(1))]).splitlines()
    f = tmp_path / "bad.10o"
    f.write_text("\n".join(change(lines)) + "\n")
    with pytest.raises(RinexError, match=message) as exc:
        read_rinex_obs(f)
    assert re.match(rf"{re.escape(str(f))}:\d+: ", str(exc.value))


def test_corrupt_compact_rinex(tmp_path):
    raw = (GRACE / "GRCB2080.10D").read_bytes()[:60000]
    f = tmp_path / "cut.10d"
    f.write_bytes(raw[:30000] + b"#garbage&&\n" * 20 + raw[30000:])
    with pytest.raises(RinexError, match=str(f)):
        read_rinex_obs(f)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.one_of(st.none(), st.floats(-9e8, 9e8).map(lambda x: round(x, 3))), min_size=4,
                         max_size=4), min_size=1, max_size=15))
def test_rinex2_round_trip(tmp_path_factory, rows):
    """Whatever values a writer puts in F14.3 fields come back to the millimetre, blanks as NaN."""
    obs = {f"G{j + 1:02d}": v for j, v in enumerate(rows)}
    f = tmp_path_factory.mktemp("rt") / "r.10o"
    f.write_text(rinex2([(0.0, obs)]))
    o = read_rinex_obs(f)
    for s, vals in obs.items():
        for c, v in zip(("L1", "L2", "P1", "P2"), vals):
            got = o.obs[c][0, o.index(s)]
            assert (math.isnan(got) if v is None else got == pytest.approx(v, abs=5e-4))


def test_grace_b_day():
    o = read_rinex_obs(GRACE / "GRCB2080.10D")
    assert o.version == 2.2 and o.t.size == 8640 and o.t[-1] == 86390.0 and len(o.sats) == 30
    assert o.types == ["L1", "L2", "C1", "P1", "P2", "LA", "SA", "S1", "S2"]
    i = o.index("G11")                     # the first record of the file
    assert o.obs["L1"][0, i] == pytest.approx(107576007.037, abs=1e-4)
    assert o.obs["P2"][0, i] == pytest.approx(20471037.276, abs=1e-4) and o.ssi["L1"][0, i] == 8


def test_antex_satellites_by_date():
    atx = read_antex(GRACE / "igs05.atx")
    a = atx.satellite("G11", DAY)
    assert a.svn == "G046" and a.kind == "BLOCK IIR-A" and a.offset["G01"][2] == pytest.approx(0.971)
    assert atx.satellite("G01", DAY).svn == "G049"            # G01 was SVN 32 and 37 before
    assert atx.satellite("G01", Epoch("2000-01-01T00:00:00", "GPS")).svn == "G032"
    off, var = a.ionosphere_free(1575.42e6, 1227.60e6)
    assert off[2] == pytest.approx(0.971) and var.size == a.zen.size == 15
    with pytest.raises(AntexError, match="no antenna for satellite G33"):
        atx.satellite("G33", DAY)


def test_antex_malformed(tmp_path):
    text = (GRACE / "igs05.atx").read_text().splitlines()
    k = next(i for i, l in enumerate(text) if "NOAZI" in l)
    text[k] = text[k][:8] + " 1.0 2.0"
    f = tmp_path / "bad.atx"
    f.write_text("\n".join(text))
    with pytest.raises(AntexError, match=rf"{f}:{k + 1}: NOAZI has 2 values"):
        read_antex(f)


def test_sp3_days_and_clocks():
    rot = IAU2006Rotation(DAY)
    sp3 = read_sp3([GRACE / f"COD1594{d}.EPH" for d in (1, 2, 3)], rot)
    assert sp3.ts[0] == -86400.0 and sp3.ts[-1] == 2 * 86400.0 - 900.0 and len(sp3.prns) == 32
    g01 = sp3.index("G01")
    assert np.isnan(sp3.C[g01]).sum() == 69                   # flagged 999999.999999: unhealthy
    i = sp3.index("G11")
    c = sp3.clocks(np.array([i, i]), np.array([0.0, 450.0]))
    assert c[0] == pytest.approx(-78.296033e-6, abs=1e-12)
    assert c[1] == pytest.approx(0.5 * (sp3.C[i, 96] + sp3.C[i, 97]), abs=1e-15)
    # a clock record flagged bad is not interpolated across
    k = int(np.nonzero(np.isnan(sp3.C[g01]) & (sp3.ts > 0) & (sp3.ts < 86400))[0][0])
    assert np.isnan(sp3.clocks(np.array([g01]), np.array([sp3.ts[k] - 300.0]))[0])
    with pytest.raises(ValueError, match="outside the SP3 span"):
        sp3.clocks(np.array([i]), np.array([3 * 86400.0]))
