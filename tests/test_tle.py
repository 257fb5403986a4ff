"""TLE parsing/formatting and SGP4."""
import re

import numpy as np
import pytest
from sgp4.api import Satrec

from models.frames import teme_to_gcrf
from models.time import Epoch
from models.tle import SGP4, TLE, TLEError, checksum, read_tle_file

L1 = "1 25544U 98067A   04273.50000000  .00016717  00000-0  10270-3 0  9008"
L2 = "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391 12345"


def test_parse_fields():
    t = TLE.from_lines(L1, L2)
    assert t.satnum == 25544 and t.intl_designator == "98067A"
    assert t.epoch.iso() == "2004-09-29T12:00:00.000000"
    assert t.bstar == pytest.approx(1.027e-4) and t.ndot == pytest.approx(1.6717e-4)
    assert t.eccentricity == pytest.approx(6.703e-4) and t.mean_motion == 15.72125391


def test_round_trip_is_exact():
    t = TLE.from_lines(L1, L2)
    assert t.lines() == (L1, L2)


def test_formatting_exponent_fields_and_negative_values():
    t = TLE.from_lines(L1, L2).with_(bstar=-3.2456e-5, nddot=1.23456e-9, ndot=-0.00001234)
    l1, l2 = t.lines()
    assert l1[53:61] == "-32456-4" and l1[44:52] == " 12346-8" and l1[33:43] == "-.00001234"
    back = TLE.from_lines(l1, l2)
    assert back.bstar == pytest.approx(-3.2456e-5) and back.nddot == pytest.approx(1.2346e-9)
    assert checksum(l1) == int(l1[68])


def test_alpha5_catalogue_numbers():
    t = TLE.from_lines(L1, L2).with_(satnum=123456)
    l1, l2 = t.lines()
    assert l1[2:7] == "C3456"
    assert TLE.from_lines(l1, l2).satnum == 123456


@pytest.mark.parametrize("l1, l2, msg", [
    (L1[:-1] + "0", L2, "line 1, column 69 (checksum)"),
    (L1[:40], L2, "line 1: 40 characters"),
    (L1, "3" + L2[1:], "line 2, column 1"),
    (L1, L2[:2] + "25545" + L2[7:], "catalogue number"),
    (L1[:20] + "x" + L1[21:], L2, "columns 21-32 (epoch day of year)"),
    (L1[:53] + " 10270x3" + L1[61:], L2, "columns 54-61 (B*)"),
    (L1, L2[:8] + " 51.6x16" + L2[16:], "columns 9-16 (inclination)"),
])
def test_malformed_lines_name_the_column(l1, l2, msg):
    # fix the checksum of a deliberately modified line so the field error is what is reported
    def fix(ln):
        return ln[:68] + str(checksum(ln)) if len(ln) == 69 and "checksum" not in msg else ln
    with pytest.raises(TLEError, match=re.escape(msg)):
        TLE.from_lines(fix(l1), fix(l2))


@pytest.mark.parametrize("kw, field", [
    (dict(mean_motion=123.0), "mean motion"),
    (dict(rev_number=123456), "revolution number"),
    (dict(bstar=1.5e12), "B\\*"),
    (dict(ndot=1.5), "ndot"),
    (dict(satnum=400000), "catalogue number"),
    (dict(element_number=12345), "element set number"),
])
def test_overflowing_fields_are_refused(kw, field):
    with pytest.raises(TLEError, match=field):
        TLE.from_lines(L1, L2).with_(**kw).lines()


def test_read_file_names_the_line(tmp_path):
    p = tmp_path / "sats.tle"
    p.write_text(f"ISS\n{L1}\n{L2}\n{L1}\n{L2[:-1]}0\n")
    with pytest.raises(TLEError, match="sats.tle:4: line 2, column 69"):
        read_tle_file(p)
    p.write_text(f"ISS\n{L1}\n{L2}\n")
    (t,) = read_tle_file(p)
    assert t.name == "ISS"


def test_sgp4_matches_the_sgp4_package():
    t = TLE.from_lines(L1, L2)
    times = t.epoch + np.array([0.0, 3600.0, 86400.0])
    r, v = SGP4(t).teme(times)
    sat = Satrec.twoline2rv(L1, L2)
    for k, ep in enumerate([times[i] for i in range(3)]):
        jd1, jd2 = ep.jd("UTC")
        e, rr, vv = sat.sgp4(float(jd1), float(jd2))
        assert e == 0
        assert np.allclose(r[0, k], np.array(rr) * 1e3, atol=1e-6)
        assert np.allclose(v[0, k], np.array(vv) * 1e3, atol=1e-9)


def test_teme_to_gcrf_vallado_example():
    """Vallado, Crawford, Hujsak, Kelso (2006), 'Revisiting Spacetrack Report #3', TEME example."""
    ep = Epoch("2004-04-06T07:51:28.386009", "UTC")
    r = np.array([5094.18016210, 6127.64465950, 6380.34453270]) * 1e3
    v = np.array([-4.746131487, 0.785818041, 5.531931288]) * 1e3
    rg, vg = teme_to_gcrf(ep, r, v)
    # published GCRF (via IAU-76/FK5 with EOP corrections): differs from IAU 2006 at the decimetre level at most
    assert np.linalg.norm(rg - np.array([5102.508958, 6123.011401, 6378.136928]) * 1e3) < 1.0
    assert np.linalg.norm(vg - np.array([-4.74322016, 0.79053650, 5.53375528]) * 1e3) < 1e-3
